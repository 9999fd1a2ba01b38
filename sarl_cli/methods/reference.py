"""What the reference representations share: no training, and a fixed latent action space.

A reference (``oracle``, ``random``) calibrates policy results: the same policy algorithm on
the env's true state and on random features brackets what a learned encoder can add. Neither
learns ψ_e or δ_d, so TD3 gets a fixed latent action space of dimension K (discrete) or d (a
box) instead:

- K discrete actions: env action a is the corner ψ(a) = 2·onehot(a) − 1 of the box
  [−1, 1]^K, and ā decodes to argmax_k ā_k, which splits the box into K equal cells;
- a box [low, high]^d: ψ(a) maps the box affinely onto [−1, 1]^d, and ā decodes by the
  inverse map (clipped into the box by ``Representation.decode_actions``), so TD3 acts in
  the env's own actions, rescaled.

This is *not* the paper's learned, state-dependent ψ_e; it only lets TD3 run on a reference
so that its curve can be set beside DQN's.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from sarl_cli.actions import ActionSpace
from sarl_cli.methods.base import Batch, RepresentationMethod
from sarl_cli.repr_config import ReprConfig


class CornerActionCode(nn.Module):
    """ψ(s̄, a) = 2·onehot(a) − 1, the same for every state."""

    def forward(self, state: torch.Tensor, onehot: torch.Tensor) -> torch.Tensor:
        return 2.0 * onehot - 1.0


class BoxScaling(nn.Module):
    """The affine map between a box [low, high]^d and [−1, 1]^d. Its bounds are buffers that
    follow the module's device but stay out of the checkpoint: the recorded action space
    rebuilds them."""

    def __init__(self, action_space: ActionSpace) -> None:
        super().__init__()
        self.register_buffer("low", torch.tensor(action_space.low), persistent=False)
        self.register_buffer("high", torch.tensor(action_space.high), persistent=False)


class BoxActionCode(BoxScaling):
    """ψ(s̄, a) = 2·(a − low)/(high − low) − 1, the same for every state."""

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return 2.0 * (action - self.low) / (self.high - self.low) - 1.0


class BoxActionDecode(BoxScaling):
    """δ(ā) = low + (ā + 1)/2·(high − low), the inverse of :class:`BoxActionCode`."""

    def forward(self, latent_action: torch.Tensor) -> torch.Tensor:
        return self.low + (latent_action + 1.0) / 2.0 * (self.high - self.low)


class ReferenceMethod(RepresentationMethod):
    """Base of the untrained references: a fixed action space of dimension K or d, no losses."""

    has_action_encoder = True
    trainable = False

    def __init__(self, config, obs_shape, action_space):
        super().__init__(config, obs_shape, action_space)
        if self.action_space.is_discrete:
            self.action_encoder = CornerActionCode()
            self.action_decoder = nn.Identity()  # logits = ā, decoded by argmax
        else:
            self.action_encoder = BoxActionCode(self.action_space)
            self.action_decoder = BoxActionDecode(self.action_space)

    @classmethod
    def configure(cls, config: ReprConfig, state_dim: int, action_space: ActionSpace) -> ReprConfig:
        return dataclasses.replace(config, action_dim=action_space.dim, epochs=0)

    def calibrate(self, features: torch.Tensor) -> None:
        """Fit whatever the reference takes from the training split (nothing by default)."""

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        raise NotImplementedError(f"the {self.name} representation is not trained")
