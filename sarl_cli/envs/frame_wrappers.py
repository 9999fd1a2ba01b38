"""The frames of an env whose observation is no image, and the size of any env's frames:
``--pixels`` renders them (the vector observation, or a Dict or Tuple of vectors, becoming the
ground-truth state) and ``--obs-size`` resizes them."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


def resize_frame(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W, C) uint8 -> (h, w, C) uint8: area averaging when shrinking (each output pixel is
    the mean of the input area it covers, so thin lines fade rather than vanish or alias),
    bilinear when growing."""
    from PIL import Image

    height, width = size
    if frame.shape[:2] == (height, width):
        return frame
    shrink = frame.shape[0] >= height and frame.shape[1] >= width
    resample = Image.Resampling.BOX if shrink else Image.Resampling.BILINEAR
    if frame.shape[2] == 3:
        return np.asarray(Image.fromarray(frame, "RGB").resize((width, height), resample))
    channels = [
        np.asarray(Image.fromarray(frame[:, :, c], "L").resize((width, height), resample))
        for c in range(frame.shape[2])
    ]
    return np.stack(channels, axis=-1)


def state_layout(space: gym.Space) -> list[tuple[str, int]] | None:
    """The named pieces (name, size) of the ground-truth state vector that observations of
    ``space`` give under --pixels: one unnamed piece for a flat Box or a Discrete, one per
    leaf of a Dict or Tuple in the space's own (fixed) order, ``"position"`` or
    ``"arm/velocity"``; None where an observation is no state (an image, a leaf of images)."""
    if isinstance(space, gym.spaces.Discrete):
        return [("", 1)]
    if isinstance(space, gym.spaces.Box):
        return [("", int(np.prod(space.shape)))] if len(space.shape) <= 1 else None
    if isinstance(space, gym.spaces.Dict):
        items = list(space.spaces.items())
    elif isinstance(space, gym.spaces.Tuple):
        items = list(enumerate(space.spaces))
    else:
        return None
    layout = []
    for key, subspace in items:
        inner = state_layout(subspace)
        if inner is None:
            return None
        layout += [(f"{key}/{name}" if name else str(key), size) for name, size in inner]
    return layout


def flatten_state(space: gym.Space, obs: Any) -> np.ndarray:
    """An observation of ``space`` as the float32 state vector :func:`state_layout` names."""
    if isinstance(space, gym.spaces.Dict):
        return np.concatenate([flatten_state(sub, obs[key]) for key, sub in space.spaces.items()])
    if isinstance(space, gym.spaces.Tuple):
        parts = zip(space.spaces, obs, strict=True)
        return np.concatenate([flatten_state(sub, part) for sub, part in parts])
    return np.asarray(obs, dtype=np.float32).reshape(-1)


class RenderedFrames(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """``--pixels``: observations become ``render()`` frames; a vector observation of the env,
    or a Dict or Tuple of them (dm_control's positions and velocities), becomes
    ``info["state"]`` (float32, flattened in :func:`state_layout`'s order), the ground truth
    the probe metrics read."""

    def __init__(self, env: gym.Env, frame_shape: tuple[int, ...]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, frame_shape=tuple(frame_shape))
        gym.Wrapper.__init__(self, env)
        self.state_layout = state_layout(env.observation_space)
        self.vector_state = self.state_layout is not None
        self.state_space = env.observation_space
        self.observation_space = gym.spaces.Box(0, 255, tuple(frame_shape), np.uint8)

    def _frame(self, obs, info: dict) -> tuple[np.ndarray, dict]:
        if self.vector_state:
            info = {**info, "state": flatten_state(self.state_space, obs)}
        return np.asarray(self.env.render(), dtype=np.uint8), info

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._frame(obs, info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        frame, info = self._frame(obs, info)
        return frame, reward, terminated, truncated, info


class ImageFrames(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """(H, W) grey frames get their channel axis; ``obs_size`` resizes every frame."""

    def __init__(self, env: gym.Env, obs_size: tuple[int, int] | None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, obs_size=obs_size)
        gym.ObservationWrapper.__init__(self, env)
        shape = env.observation_space.shape
        channels = shape[2] if len(shape) == 3 else 1
        self.obs_size = obs_size
        self.observation_space = gym.spaces.Box(
            0, 255, (*(obs_size or shape[:2]), channels), np.uint8
        )

    def observation(self, observation: np.ndarray) -> np.ndarray:
        frame = np.asarray(observation, dtype=np.uint8)
        if frame.ndim == 2:
            frame = frame[:, :, None]
        return resize_frame(frame, self.obs_size) if self.obs_size else frame
