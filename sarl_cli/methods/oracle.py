"""``oracle``: the env's ground-truth state as the latent state (a reference, not learned).

φ(s) is the env's probe features of ``info["state"]`` (mazes: the agent's row and column, and
the distractors' where present; the robot: x, y, cos and sin of the heading, and the distance
to the target), scaled per dimension to [−1, 1] over the training split's range. It reads the
state the env reports, never pixels: :meth:`Representation.encode` and ``Policy.act`` take it
as ``state=``, and refuse to run without it.
"""

from __future__ import annotations

import dataclasses

import torch

from sarl_cli.methods.reference import ReferenceMethod
from sarl_cli.methods.registry import register


@register
class Oracle(ReferenceMethod):
    name = "oracle"
    summary = "ground-truth state scaled to [-1, 1] (reference; reads info['state'], no pixels)"
    reads_state = True

    def __init__(self, config, obs_shape, action_space):
        super().__init__(config, obs_shape, action_space)
        self.register_buffer("center", torch.zeros(config.latent_dim))
        self.register_buffer("half_range", torch.ones(config.latent_dim))

    @classmethod
    def configure(cls, config, state_dim, action_space):
        config = super().configure(config, state_dim, action_space)
        return dataclasses.replace(config, latent_dim=state_dim)

    def calibrate(self, features: torch.Tensor) -> None:
        low, high = features.min(0).values, features.max(0).values
        self.center.copy_((high + low) / 2)
        # a constant feature (e.g. a distractor-free maze's fixed goal) maps to 0, not to inf
        self.half_range.copy_(torch.where(high > low, (high - low) / 2, torch.ones_like(high)))

    def encode_state(self, features: torch.Tensor) -> torch.Tensor:
        """(B, state features) float -> (B, latent_dim) latents in about [−1, 1]."""
        return (features.to(self.center.dtype) - self.center) / self.half_range

    def encode(self, frames: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError("the oracle encodes ground-truth states, not frames")
