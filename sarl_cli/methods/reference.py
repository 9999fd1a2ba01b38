"""What the reference representations share: no training, and a fixed latent action space.

A reference (``oracle``, ``random``) calibrates policy results: the same policy algorithm on
the env's true state and on random features brackets what a learned encoder can add. Neither
learns ψ_e or δ_d, so TD3 gets a fixed latent action space instead: env action a is the corner
ψ(a) = 2·onehot(a) − 1 of the box [−1, 1]^K, and ā decodes to argmax_k ā_k, which splits the
box into K equal cells. This is *not* the paper's learned, state-dependent ψ_e; it only lets
TD3 run on a reference so that its curve can be set beside DQN's.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from sarl_cli.methods.base import Batch, RepresentationMethod
from sarl_cli.repr.config import ReprConfig


class CornerActionCode(nn.Module):
    """ψ(s̄, a) = 2·onehot(a) − 1, the same for every state."""

    def forward(self, state: torch.Tensor, onehot: torch.Tensor) -> torch.Tensor:
        return 2.0 * onehot - 1.0


class ReferenceMethod(RepresentationMethod):
    """Base of the untrained references: a fixed action space of dimension K, no losses."""

    has_action_encoder = True
    trainable = False

    def __init__(self, config, obs_shape, n_actions):
        super().__init__(config, obs_shape, n_actions)
        self.action_encoder = CornerActionCode()
        self.action_decoder = nn.Identity()  # logits = ā, decoded by argmax

    @classmethod
    def configure(cls, config: ReprConfig, state_dim: int, n_actions: int) -> ReprConfig:
        return dataclasses.replace(config, action_dim=n_actions, epochs=0)

    def calibrate(self, features: torch.Tensor) -> None:
        """Fit whatever the reference takes from the training split (nothing by default)."""

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        raise NotImplementedError(f"the {self.name} representation is not trained")
