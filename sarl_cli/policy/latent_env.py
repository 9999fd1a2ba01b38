"""An env seen through a frozen representation: observations become latent states.

The encoder is frozen and frames are deterministic functions of the state, so latents are
cached by frame bytes: on a grid maze every distinct frame is encoded once per run, which
makes the encoder's cost vanish from the loop (on the robot the cache simply misses).
"""

from __future__ import annotations

from collections import OrderedDict

import gymnasium as gym
import numpy as np

from sarl_cli.repr.api import Representation


class LatentCache:
    """frame bytes -> latent, least-recently-used, bounded to about ``max_bytes`` of frames.

    A representation that reads the ground-truth state (the ``oracle``) is not cached: its
    encoding is one affine map of the state.
    """

    def __init__(self, representation: Representation, max_bytes: int = 128 * 2**20) -> None:
        self.representation = representation
        self.max_bytes = max_bytes
        self._latents: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self.hits = self.misses = 0

    def __call__(self, frame: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        if self.representation.reads_state:
            return self.representation.encode(None, state=state)
        key = frame.tobytes()
        latent = self._latents.get(key)
        if latent is None:
            self.misses += 1
            latent = self.representation.encode(frame[None])[0]
            self._latents[key] = latent
            if len(self._latents) * len(key) > self.max_bytes:
                self._latents.popitem(last=False)
        else:
            self.hits += 1
            self._latents.move_to_end(key)
        return latent


class LatentObservation(gym.Wrapper):
    """``obs`` -> φ_e(obs) as a float32 Box (φ of ``info["state"]`` for the oracle); ``info``
    keeps the env's ground truth."""

    def __init__(self, env: gym.Env, cache: LatentCache) -> None:
        super().__init__(env)
        self.cache = cache
        dim = cache.representation.latent_dim
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self.cache(obs, info.get("state")), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.cache(obs, info.get("state")), reward, terminated, truncated, info
