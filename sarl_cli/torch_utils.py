"""Small torch helpers shared by the training stages: device choice, seeding, autocast, MLPs."""

from __future__ import annotations

import contextlib
import random

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sarl_cli.errors import UsageError
from sarl_cli.validation import device_name


def resolve_device(name: str) -> torch.device:
    """``auto`` -> cuda when available, else cpu; ``cuda`` without a GPU is a usage error."""
    if device_name(name) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UsageError("--device cuda was asked for, but torch sees no CUDA device")
    return torch.device(name)


def seed_everything(seed: int) -> torch.Generator:
    """Seed python, numpy and torch; returns a CPU generator for sampling in the loop."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    generator = torch.Generator()
    generator.manual_seed(seed)
    return generator


def autocast(device: torch.device, enabled: bool):
    """bfloat16 autocast on ``device`` when enabled, else a no-op context."""
    if not enabled:
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...] = (64, 32)) -> nn.Sequential:
    """ReLU MLP with a linear output layer (representation heads and policy networks alike)."""
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def member_baddbmm(bias: torch.Tensor, x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """``baddbmm(bias, x, weight)`` whose every member's result is independent of how many
    members share the call, so seeds batched together compute what each computes alone.

    torch sends a one-column product through another kernel, whose sums depend on the member
    count; a repeated second column keeps it on the batched gemm, whose members do not."""
    if weight.shape[-1] != 1:
        return torch.baddbmm(bias, x, weight)
    return torch.baddbmm(bias.expand(*bias.shape[:-1], 2), x, weight.expand(-1, -1, 2))[..., :1]


def rowwise_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``F.linear`` on (N, in) rows, each row its own matrix-vector product: the slow but
    always row-independent form of :func:`row_independent_linear`."""
    rows = len(x)
    weights = weight.t().expand(rows, *weight.t().shape)
    return member_baddbmm(bias.expand(rows, 1, -1), x[:, None, :], weights).squeeze(1)


#: GEMMs of at least this many rows gave each row the same bits whatever its neighbours and
#: its position (MKL on Intel AVX-512/AMX, 2026-12); fewer rows take other kernels, whose
#: sums change with the row count. :func:`row_independent_linear` checks it per layer.
GEMM_MIN_ROWS = 16
_ROWS_INDEPENDENT: dict[tuple, bool] = {}


def row_independent_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor):
    """``F.linear`` on (N, in) rows whose every output row is bit-identical however many rows
    share the call and wherever it sits among them.

    A gemm's blocking depends on its row count, so a frozen encoder's latent of a frame would
    change in the last bit with the frames (of other seeds) encoded beside it. Batches are
    padded to :data:`GEMM_MIN_ROWS`, where the gemm's sums no longer depend on the rows; a
    probe on the layer's own weights checks that at first use (per shape, dtype, device and
    autocast state), and where it fails each row is its own matrix-vector product instead.
    """
    key = (tuple(weight.shape), x.dtype, x.device, torch.is_autocast_enabled(x.device.type))
    if key not in _ROWS_INDEPENDENT:
        _ROWS_INDEPENDENT[key] = _gemm_rows_independent(weight, bias, x.dtype)
    if not _ROWS_INDEPENDENT[key]:
        return rowwise_linear(x, weight, bias)
    rows = len(x)
    if rows >= GEMM_MIN_ROWS:
        return F.linear(x, weight, bias)
    padded = x.new_zeros(GEMM_MIN_ROWS, x.shape[1])
    padded[:rows] = x
    return F.linear(padded, weight, bias)[:rows]


def _gemm_rows_independent(weight: torch.Tensor, bias: torch.Tensor, dtype) -> bool:
    """Whether rows of a gemm at this layer keep their bits across row counts and positions."""
    generator = torch.Generator().manual_seed(0)
    x = torch.randn(2 * GEMM_MIN_ROWS + 3, weight.shape[1], generator=generator)
    x = x.to(weight.device, dtype)
    whole = F.linear(x, weight, bias)
    least = F.linear(x[:GEMM_MIN_ROWS], weight, bias)
    shifted = F.linear(x[3 : 3 + GEMM_MIN_ROWS + 1], weight, bias)
    return torch.equal(least, whole[:GEMM_MIN_ROWS]) and torch.equal(
        shifted, whole[3 : 3 + GEMM_MIN_ROWS + 1]
    )


class _RowIndependentForward:
    """The forward of one ``nn.Linear`` (or subclass), by :func:`row_independent_linear`."""

    def __init__(self, layer: nn.Linear) -> None:
        self.layer, self.linear_forward = layer, layer.forward

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != 2:  # the layer flattens its own input (FeatureMapLinear): let it
            flat = getattr(self.layer, "flatten_input", None)
            if flat is None:
                return self.linear_forward(x)
            x = flat(x)
        return row_independent_linear(x, self.layer.weight, self.layer.bias)


def make_rows_independent(module: nn.Module) -> nn.Module:
    """Evaluate every linear layer of a frozen ``module`` by :func:`row_independent_linear`,
    so each sample's output is bit-identical whatever else shares its batch. Convolutions
    already are, on the CPU (a test checks both). Inference only."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear) and not isinstance(layer.forward, _RowIndependentForward):
            layer.forward = _RowIndependentForward(layer)
    return module
