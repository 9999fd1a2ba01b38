"""A representation's state encoder φ_e as a stable-baselines3 features extractor.

Needs the ``sb3`` extra (``pip install 'sarl[sb3]'``). SB3 hands an extractor its image
observations channels-first and scaled to [0, 1]; :class:`SarlExtractor` gives them to φ_e as
``Representation.encode`` gives it uint8 frames, so with ``freeze=True`` its features are
``encode``'s latents bit for bit. A frozen encoder is better served by the wrapper
(:func:`sarl_cli.make_env`), which encodes each frame once instead of on every gradient step,
as SB3's maintainers advise; the extractor's use is ``freeze=False``, which fine-tunes a copy
of φ_e with the RL loss.

    from stable_baselines3 import PPO
    from sarl_cli.sb3 import SarlExtractor

    policy_kwargs = {"features_extractor_class": SarlExtractor,
                     "features_extractor_kwargs": {"representation": "runs/repr/maze6-sarl-s0.pt",
                                                   "freeze": False}}
    PPO("CnnPolicy", env, policy_kwargs=policy_kwargs)
"""

from __future__ import annotations

import copy
from pathlib import Path

import gymnasium as gym
import torch

from sarl_cli.errors import UsageError

try:
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
except ImportError:  # the extra is not installed
    raise ImportError("sarl_cli.sb3 needs stable-baselines3: pip install 'sarl[sb3]'") from None

from sarl_cli.repr.api import Representation, load_representation


class SarlExtractor(BaseFeaturesExtractor):
    """φ_e of a sarl representation as SB3's features, ``latent_dim`` of them.

    Args:
        observation_space: SB3's (channels-first) image space of the env's frames.
        representation: a representation checkpoint's path, or a loaded one.
        freeze: keep φ_e fixed (its features are then ``Representation.encode``'s latents);
            False trains a copy of it with the policy (the checkpoint is never changed).
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        representation: str | Path | Representation,
        freeze: bool = True,
    ) -> None:
        rep = (
            representation
            if isinstance(representation, Representation)
            else load_representation(representation)
        )
        if rep.reads_state:
            raise UsageError(f"the {rep.method} representation reads states, not frames")
        height, width, channels = rep.model.obs_shape
        if tuple(observation_space.shape) != (channels, height, width):
            raise UsageError(
                f"the representation encodes {channels}x{height}x{width} frames (channels "
                f"first, as SB3 gives them), the env's are {tuple(observation_space.shape)}"
            )
        super().__init__(observation_space, rep.latent_dim)
        self.freeze, self.representation = freeze, rep
        self.encoder = None if freeze else copy.deepcopy(rep.model.encoder).float().requires_grad_()

    def apply(self, fn):
        """Nothing: φ_e keeps its trained weights (SB3's orthogonal initialisation applies
        itself to the features extractor, which would erase them)."""
        return self

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        if self.freeze:  # encode's own computation, on the frames SB3 scaled
            frames = observations.mul(255.0).round_().to(torch.uint8).permute(0, 2, 3, 1)
            return self.representation.encode_tensor(frames.cpu().numpy()).to(observations)
        features = observations.contiguous(memory_format=torch.channels_last)
        return self.encoder.head(self.encoder.convs(features))
