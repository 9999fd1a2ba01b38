"""The gymnasium face of a batched env core: one member of a batch of size one.

Each env family is written once, batched (a :class:`~sarl_cli.envs.batched.BatchedEnv`:
``BatchedMaze``, ``BatchedRobot``); its gymnasium class only adds the docstring, the arguments
and any extras, so the two can never disagree about dynamics or rewards.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from sarl_cli.envs.batched import BatchedEnv


class BatchedEnvView(gym.Env):
    """A one-member batch seen as a gymnasium env; seeding goes through ``reset(seed=...)``.

    Args:
        batch: the batched core, built with ``n_envs=1``.
        goal: what ``info["goal"]`` reports.
        render_mode: ``None`` or ``"rgb_array"``.
    """

    def __init__(self, batch: BatchedEnv, goal: tuple[float, ...], render_mode: str | None) -> None:
        self._batch = batch
        self._goal = np.array(goal, np.float32)
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0, 255, batch.obs_shape, np.uint8)
        self._actions = batch.action_space
        self.action_space = self._actions.to_gym()

    def _info(self) -> dict[str, Any]:
        return {
            "state": self._batch.state()[0],
            "goal": self._goal.copy(),  # a fresh array per call: callers keep infos
            "is_success": bool(self._batch.reached[0]),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._batch.rng = self.np_random
        self._batch.reset()
        return self._batch.observe()[0], self._info()

    def step(self, action):
        if self._actions.is_discrete:
            actions = np.array([int(action)])
        else:
            actions = np.asarray(action, dtype=np.float32).reshape(1, *self._actions.shape)
        reward, terminated = self._batch.step(actions)
        return self._batch.observe()[0], float(reward[0]), bool(terminated[0]), False, self._info()
