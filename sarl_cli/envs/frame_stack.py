"""``--frame-stack K``: each observation is the last K frames, concatenated along channels.

The paper assumes Markovian observations (its footnote on φ_e): one frame must tell the state.
A rendered control task breaks that: one frame of Pendulum or MountainCar shows where the
pole or the car is, never how fast it moves. K frames side by side do, as in DQN's Atari
setup. Frames are concatenated along the channel axis, (H, W, C) -> (H, W, C*K), oldest first,
so the paper's convolutional encoder takes them unchanged; on reset the first frame fills all
K slots, so every observation of an episode has the same shape and comes from that episode.
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np


class FrameStack(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The last ``k`` (H, W, C) uint8 frames of ``env`` as one (H, W, C*k) frame, oldest first.

    Args:
        env: an env whose observations are (H, W, C) uint8 frames.
        k: how many frames each observation holds (1 leaves them as they are).
    """

    def __init__(self, env: gym.Env, k: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, k=k)
        gym.Wrapper.__init__(self, env)
        height, width, channels = env.observation_space.shape
        self.k = k
        self._frames: deque[np.ndarray] = deque(maxlen=k)
        self.observation_space = gym.spaces.Box(0, 255, (height, width, channels * k), np.uint8)

    def _stacked(self) -> np.ndarray:
        return np.concatenate(self._frames, axis=-1)

    def reset(self, **kwargs):
        frame, info = self.env.reset(**kwargs)
        self._frames.extend([frame] * self.k)
        return self._stacked(), info

    def step(self, action):
        frame, reward, terminated, truncated, info = self.env.step(action)
        self._frames.append(frame)
        return self._stacked(), reward, terminated, truncated, info
