"""The networks every method shares (paper §4.3, SPEC §4.1).

Pixel inputs are uint8 (B, H, W, C) frames; :func:`to_input` scales them to [0, 1] and permutes
to NCHW *without* a copy, which is the channels_last layout the CPU convolutions prefer.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from sarl_cli.torch_utils import mlp


def to_input(frames: torch.Tensor) -> torch.Tensor:
    """uint8 (B, H, W, C) -> float (B, C, H, W) in [0, 1], channels_last in memory.

    The permute of contiguous HWC frames is channels_last already; converting with the format
    stated also gives a batch of one normal strides where its batch stride was arbitrary (a
    numpy ``frame[None]`` has stride 0 there), which sends the convolutions down another
    kernel with other rounding."""
    channels_first = frames.permute(0, 3, 1, 2)
    return channels_first.to(torch.float32, memory_format=torch.channels_last).div_(255.0)


class StateEncoder(nn.Module):
    """φ_e: Conv(3→32, 3×3) ReLU, Conv(32→64, 5×5) ReLU, FC 64, FC 32, FC → latent (linear).

    Stride 1 and no padding, the literal reading of the paper (PRAE's encoder has this shape).
    """

    def __init__(self, obs_shape: tuple[int, int, int], latent_dim: int) -> None:
        super().__init__()
        height, width, channels = obs_shape
        # In-place ReLUs: the same values and gradients without a second 50M-element map.
        self.convs = nn.Sequential(
            nn.Conv2d(channels, 32, 3), nn.ReLU(True), nn.Conv2d(32, 64, 5), nn.ReLU(True)
        )
        # mlp(flat, latent_dim, (64, 32)), with the first layer reading the conv map directly.
        first = FeatureMapLinear((64, height - 6, width - 6), 64)
        self.head = nn.Sequential(first, nn.ReLU(), *mlp(64, latent_dim, (32,)))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """uint8 (B, H, W, C) frames -> (B, latent_dim) latent states."""
        return self.head(self.convs(to_input(frames)))


class StridedEncoder(nn.Module):
    """φ_e for larger frames (84×84), in the shape SAC-AE and CURL use: four 3×3 convolutions
    of 32 filters, the first at stride 2, then FC 64, LayerNorm, ReLU, FC 32, FC → latent.

    The paper's stride-1 encoder would hold 78·78·64·64 ≈ 25M weights in its first FC layer
    on 84×84 frames; this one holds 35·35·32·64 ≈ 2.5M there, and a quarter of the conv work.
    """

    def __init__(self, obs_shape: tuple[int, int, int], latent_dim: int) -> None:
        super().__init__()
        height, width, channels = obs_shape
        layers = [nn.Conv2d(channels, 32, 3, stride=2), nn.ReLU(True)]
        for _ in range(3):
            layers += [nn.Conv2d(32, 32, 3), nn.ReLU(True)]
        self.convs = nn.Sequential(*layers)
        first = FeatureMapLinear((32, *strided_map(height, width)), 64)
        self.head = nn.Sequential(first, nn.LayerNorm(64), nn.ReLU(), *mlp(64, latent_dim, (32,)))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """uint8 (B, H, W, C) frames -> (B, latent_dim) latent states."""
        return self.head(self.convs(to_input(frames)))


def strided_map(height: int, width: int) -> tuple[int, int]:
    """The (H, W) of :class:`StridedEncoder`'s last feature map for (height, width) frames."""
    return (height - 3) // 2 + 1 - 6, (width - 3) // 2 + 1 - 6


#: φ_e's architectures (``ReprConfig.encoder``): the paper's, and one for larger frames.
ENCODERS = {"paper": StateEncoder, "strided": StridedEncoder}


def encoder_fc_weights(encoder: str, height: int, width: int) -> int:
    """Weights of ``encoder``'s first FC layer on (height, width) frames."""
    if encoder == "strided":
        map_height, map_width = strided_map(height, width)
        return 32 * map_height * map_width * 64
    return 64 * (height - 6) * (width - 6) * 64


class FeatureMapLinear(nn.Linear):
    """``nn.Linear`` on a flattened (B, C, H, W) feature map, its weight stored (H, W, C)-major.

    The flatten of a channels_last map to C-major order copies it (and its gradient back):
    57M elements per step on robot frames. Its (H, W, C)-major flatten is a free view, so the
    weight's columns are kept in that order instead; permuting the 7.2M-weight matrix on every
    call cost a frozen encoder 28 of its 35 ms per robot frame, and a training step two copies.
    The same sums as ``nn.Linear`` on ``features.flatten(1)``, in another order.

    ``state_dict`` holds the weight in the usual C-major column order, so checkpoints are
    the same as those of an ``nn.Linear`` on the NCHW flatten.
    """

    def __init__(self, feature_shape: tuple[int, int, int], out_features: int) -> None:
        channels, height, width = feature_shape
        super().__init__(channels * height * width, out_features)
        self.feature_shape = feature_shape
        with torch.no_grad():  # the same initial values at the same (c, h, w) as nn.Linear's
            self.weight.copy_(self.columns_to_hwc(self.weight))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) map (free for channels_last) -> (B, out_features)."""
        return F.linear(self.flatten_input(features), self.weight, self.bias)

    def flatten_input(self, features: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, H·W·C), the column order of the weight."""
        return features.permute(0, 2, 3, 1).flatten(1)

    def columns_to_hwc(self, weight: torch.Tensor) -> torch.Tensor:
        """A (out, C·H·W) weight with C-major columns -> (H, W, C)-major columns (a copy)."""
        return weight.view(-1, *self.feature_shape).permute(0, 2, 3, 1).flatten(1)

    def columns_to_chw(self, weight: torch.Tensor) -> torch.Tensor:
        """The inverse of :meth:`columns_to_hwc`."""
        channels, height, width = self.feature_shape
        return weight.view(-1, height, width, channels).permute(0, 3, 1, 2).flatten(1)

    def _save_to_state_dict(self, destination, prefix, keep_vars):
        super()._save_to_state_dict(destination, prefix, keep_vars)
        key = prefix + "weight"
        destination[key] = self.columns_to_chw(destination[key])  # a C-major copy

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        key = prefix + "weight"
        if key in state_dict and state_dict[key].shape == self.weight.shape:
            state_dict[key] = self.columns_to_hwc(state_dict[key])
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)


class TransitionModel(nn.Module):
    """T̄(s̄, x) = s̄ + ΔT(s̄, x), with ΔT an MLP 64-32 on the concatenation [s̄, x]."""

    def __init__(self, latent_dim: int, action_dim: int) -> None:
        super().__init__()
        self.delta = mlp(latent_dim + action_dim, latent_dim)

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return state + self.delta(torch.cat([state, action], dim=-1))


class RewardModel(nn.Module):
    """R̄(s̄, x): an MLP 64-32 → 1 on [s̄, x]."""

    def __init__(self, latent_dim: int, action_dim: int) -> None:
        super().__init__()
        self.net = mlp(latent_dim + action_dim, 1)

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([state, action], dim=-1)).squeeze(-1)


class ActionEncoder(nn.Module):
    """ψ_e: an MLP 64-32 → latent action with tanh output, on [s̄, a] (or a alone when
    ``state_dependent`` is False, as in JSAE), where a is the one-hot action (K entries) or a
    box's raw action vector (d entries): ``input_dim``."""

    def __init__(self, latent_dim: int, input_dim: int, action_dim: int, state_dependent: bool):
        super().__init__()
        self.state_dependent = state_dependent
        in_dim = (latent_dim if state_dependent else 0) + input_dim
        self.net = nn.Sequential(mlp(in_dim, action_dim), nn.Tanh())

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        inputs = torch.cat([state, action], dim=-1) if self.state_dependent else action
        return self.net(inputs)


class ActionDecoder(nn.Module):
    """δ_d: an MLP 64-32 with a linear output of ``output_dim``: K action logits (trained with
    cross-entropy), or a box's d action components (regressed with squared error)."""

    def __init__(self, action_dim: int, output_dim: int) -> None:
        super().__init__()
        self.net = mlp(action_dim, output_dim)

    def forward(self, latent_action: torch.Tensor) -> torch.Tensor:
        return self.net(latent_action)


class PixelDecoder(nn.Module):
    """JSAE's decoder from a latent state to a frame: FC 32-64-(32×h×w), then transposed convs.

    The paper does not give it; two stride-2 transposed convolutions grow (h, w) = (H // 4,
    W // 4) to (4h, 4w), which keeps it at about half the encoder's cost, and a last layer
    adds the remainder: a 3×3 same-size conv when H and W are multiples of 4 (48×48), else a
    transposed conv of kernel (H % 4 + 1, W % 4 + 1) (3×3 on 50×50: 12→24→48→50). Any frame
    of at least 4×4 works. Outputs logits of pixels in [0, 1].
    """

    def __init__(self, latent_dim: int, obs_shape: tuple[int, int, int]) -> None:
        super().__init__()
        height, width, channels = obs_shape
        if min(height, width) < 4:
            raise ValueError(f"PixelDecoder needs frames of at least 4x4, not {obs_shape}")
        self.obs_shape = obs_shape
        self.base = (height // 4, width // 4)
        self.fc = nn.Sequential(
            mlp(latent_dim, 32 * self.base[0] * self.base[1], (32, 64)), nn.ReLU()
        )
        extra = (height % 4, width % 4)
        last = (
            nn.Conv2d(32, channels, 3, padding=1)
            if extra == (0, 0)
            else nn.ConvTranspose2d(32, channels, (extra[0] + 1, extra[1] + 1))
        )
        self.deconvs = nn.Sequential(
            nn.ConvTranspose2d(32, 32, 4, stride=2, padding=1),
            nn.ReLU(True),
            nn.ConvTranspose2d(32, 32, 4, stride=2, padding=1),
            nn.ReLU(True),
            last,
        )

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        """(B, latent_dim) -> (B, C, H, W) pixel logits.

        The maps go channels_last first: on CPU that sends the transposed convolutions to
        oneDNN (the NCHW path is col2im-based, about 1.3× slower here in fp32, 1.5× in bf16).
        """
        maps = self.fc(latent).view(-1, 32, *self.base)
        return self.deconvs(maps.contiguous(memory_format=torch.channels_last))
