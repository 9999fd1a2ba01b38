"""The networks every method shares (paper §4.4, SPEC §4.1).

Pixel inputs are uint8 (B, H, W, C) frames; :func:`to_input` scales them to [0, 1] and permutes
to NCHW *without* a copy, which is the channels_last layout the CPU convolutions prefer.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from sarl_cli.torch_utils import mlp


def to_input(frames: torch.Tensor) -> torch.Tensor:
    """uint8 (B, H, W, C) -> float (B, C, H, W) in [0, 1], channels_last in memory."""
    return frames.permute(0, 3, 1, 2).float().div_(255.0)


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
        flat = 64 * (height - 6) * (width - 6)
        self.head = mlp(flat, latent_dim, (64, 32))
        self.frozen = False  # see freeze()
        self._permuted: tuple[tuple, torch.Tensor] | None = None

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """uint8 (B, H, W, C) frames -> (B, latent_dim) latent states."""
        features = self.convs(to_input(frames))
        if not features.is_contiguous(memory_format=torch.channels_last):
            return self.head(features.flatten(1))
        weight = self._inference_weight(features)
        return self.head[1:](channels_last_linear(features, self.head[0], weight))

    def freeze(self) -> StateEncoder:
        """Mark this encoder as used for inference only, as :class:`Representation` does: from
        now on, calls without autograd keep the first FC weight permuted to (H, W, C) order.

        Permuting the 7.2M-weight matrix on every call costs a frozen encoder most of its time
        at batch 1 (one env step's frame): about 28 of 35 ms on the robot's 48×48 frames. Only
        an explicit freeze keeps it, because an optimizer may change the weight in place
        without a trace: fused Adam does not bump the version counter. A new weight loaded
        afterwards (a new storage, version or dtype) is still picked up.
        """
        self.requires_grad_(False)
        self.frozen, self._permuted = True, None
        return self

    def _inference_weight(self, features: torch.Tensor) -> torch.Tensor | None:
        """The kept permuted FC weight of a frozen encoder outside autograd, else None."""
        if not self.frozen or torch.is_grad_enabled():
            return None
        fc = self.head[0]
        key = (fc.weight._version, fc.weight.data_ptr(), fc.weight.dtype, features.shape[1:])
        if self._permuted is None or self._permuted[0] != key:
            self._permuted = (key, permuted_weight(fc, features).contiguous())
        return self._permuted[1]


def permuted_weight(fc: nn.Linear, features: torch.Tensor) -> torch.Tensor:
    """``fc``'s weight with its inputs in the (H, W, C) order of channels_last ``features``."""
    _, channels, height, width = features.shape
    return fc.weight.view(-1, channels, height, width).permute(0, 2, 3, 1).flatten(1)


def channels_last_linear(
    features: torch.Tensor, fc: nn.Linear, weight: torch.Tensor | None = None
) -> torch.Tensor:
    """``fc(features.flatten(1))`` for channels_last ``features``, without their NCHW copy.

    The flatten of a channels_last (B, C, H, W) map copies it to C-major order (and its
    gradient back), 57M elements per step on robot frames; the (H, W, C)-ordered flatten is a
    free view, so the FC weight (8× smaller) is permuted to that order instead (``weight``,
    when the caller already holds it permuted). The same sums in another order: equal to the
    NCHW flatten up to float rounding; the weight keeps its shape.
    """
    weight = permuted_weight(fc, features) if weight is None else weight
    return F.linear(features.permute(0, 2, 3, 1).flatten(1), weight, fc.bias)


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
    """ψ_e: an MLP 64-32 → latent action with tanh output, on [s̄, one-hot a] (or one-hot a
    alone when ``state_dependent`` is False, as in JSAE)."""

    def __init__(self, latent_dim: int, n_actions: int, action_dim: int, state_dependent: bool):
        super().__init__()
        self.state_dependent = state_dependent
        in_dim = (latent_dim if state_dependent else 0) + n_actions
        self.net = nn.Sequential(mlp(in_dim, action_dim), nn.Tanh())

    def forward(self, state: torch.Tensor, onehot: torch.Tensor) -> torch.Tensor:
        inputs = torch.cat([state, onehot], dim=-1) if self.state_dependent else onehot
        return self.net(inputs)


class ActionDecoder(nn.Module):
    """δ_d: an MLP 64-32 → K action logits (trained with cross-entropy)."""

    def __init__(self, action_dim: int, n_actions: int) -> None:
        super().__init__()
        self.net = mlp(action_dim, n_actions)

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
