"""Envs for tests (``--env sarl_test_envs:ID``): ones that misbehave on purpose, for the
one-line error tests, and :class:`PointGoal`, a tiny continuous-control task to learn."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class NoRender(gym.Env):
    """A vector-observation env that cannot draw itself: ``render()`` gives None."""

    metadata = {"render_modes": []}

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.zeros(2, np.float32), 0.0, False, False, {}

    def render(self):
        return None


class BrokenRender(NoRender):
    """An env that claims rgb_array frames, but whose renderer raises."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def render(self):
        raise RuntimeError("no display")


if "NoRender-v0" not in gym.registry:
    gym.register("NoRender-v0", entry_point=NoRender, max_episode_steps=10)
    gym.register("BrokenRender-v0", entry_point=BrokenRender, max_episode_steps=10)


#: Every call of :func:`records_calls`; refusing it as a wrapper must leave this empty.
CALLS: list = []


def records_calls(env, **kwargs):
    """Not a wrapper, only a callable that returns the env: sarl must refuse it uncalled."""
    CALLS.append(env)
    return env


class ActionsOf(gym.Env):
    """8x8 frames and an action space sarl must refuse (set per registered id)."""

    metadata = {"render_modes": []}

    def __init__(self, action_space: gym.Space, render_mode: str | None = None) -> None:
        self.observation_space = gym.spaces.Box(0, 255, (8, 8, 3), np.uint8)
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros((8, 8, 3), np.uint8), {}

    def step(self, action):
        return np.zeros((8, 8, 3), np.uint8), 0.0, False, False, {}


#: id -> an action space no sarl stage can use.
BAD_ACTION_SPACES = {
    "MultiDiscreteActions-v0": gym.spaces.MultiDiscrete([2, 3]),
    "UnboundedBoxActions-v0": gym.spaces.Box(-np.inf, np.inf, (2,), np.float32),
    "HalfBoundedBoxActions-v0": gym.spaces.Box(
        np.array([-1.0, 0.0], np.float32), np.array([1.0, np.inf], np.float32)
    ),
    "ImageActions-v0": gym.spaces.Box(0, 255, (8, 8, 3), np.uint8),
    "IntegerBoxActions-v0": gym.spaces.Box(0, 4, (2,), np.int64),
}
for _id, _space in BAD_ACTION_SPACES.items():
    if _id not in gym.registry:
        gym.register(_id, entry_point=ActionsOf, kwargs={"action_space": _space})


class PointGoal(gym.Env):
    """A dot that must reach the centre of its 12x12 frame: a tiny continuous-control task on
    which TD3 learns in seconds (the learning tests of box actions).

    State: the dot's position in [0, 1]², uniformly random at reset, also given as
    ``info["state"]``. Action: a box [-1, 1] x [-2, 2] (unequal bounds, so a policy that
    ignores the scaling shows), moving the dot by 0.15 · a / high per step, clipped to the
    square. Reward: minus the distance to the centre after the step. An episode ends, with
    ``is_success``, once the dot is within 0.1 of the centre (or after 25 steps).
    """

    metadata = {"render_modes": []}
    SIZE, GOAL, RADIUS, SPEED = 12, 0.5, 0.1, 0.15
    HIGH = np.array([1.0, 2.0], np.float32)

    def __init__(self, render_mode: str | None = None) -> None:
        self.observation_space = gym.spaces.Box(0, 255, (self.SIZE, self.SIZE, 3), np.uint8)
        self.action_space = gym.spaces.Box(-self.HIGH, self.HIGH, dtype=np.float32)
        self.position = np.zeros(2)

    def _frame(self) -> np.ndarray:
        frame = np.zeros((self.SIZE, self.SIZE, 3), np.uint8)
        row, col = np.rint(self.position * (self.SIZE - 2)).astype(int)
        frame[row : row + 2, col : col + 2] = (255, 128, 0)
        return frame

    def _info(self, success: bool) -> dict:
        return {"state": self.position.astype(np.float32), "is_success": success}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position = self.np_random.uniform(0.0, 1.0, 2)
        return self._frame(), self._info(False)

    def step(self, action):
        move = self.SPEED * np.clip(action, -self.HIGH, self.HIGH) / self.HIGH
        self.position = np.clip(self.position + move, 0.0, 1.0)
        distance = float(np.linalg.norm(self.position - self.GOAL))
        success = distance < self.RADIUS
        return self._frame(), -distance, success, False, self._info(success)


if "PointGoal-v0" not in gym.registry:
    gym.register("PointGoal-v0", entry_point=PointGoal, max_episode_steps=25)


class LegacyRandomPointGoal(PointGoal):
    """PointGoal drawing its starts from a legacy ``RandomState``, as dm_control's tasks do
    (shimmy hands theirs on as ``np_random``)."""

    def reset(self, *, seed=None, options=None):
        if seed is not None or not isinstance(self._np_random, np.random.RandomState):
            self._np_random = np.random.RandomState(seed)
        self.position = self.np_random.uniform(0.0, 1.0, 2)
        return self._frame(), self._info(False)


if "LegacyRandomPointGoal-v0" not in gym.registry:
    gym.register(
        "LegacyRandomPointGoal-v0", entry_point=LegacyRandomPointGoal, max_episode_steps=25
    )


class DictPointGoal(PointGoal):
    """PointGoal whose observation is a Dict of vectors, as dm_control's through shimmy is
    (``velocity`` first: the state's order is the space's, not the insertion's), rendering its
    frames for ``--pixels``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None) -> None:
        super().__init__()
        self.render_mode = render_mode
        box = gym.spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.observation_space = gym.spaces.Dict(
            {"position": box, "velocity": box, "time": gym.spaces.Box(0, 25, (), np.float64)}
        )
        self.velocity, self.t = np.zeros(2), 0

    def _obs(self) -> dict:
        return {"position": self.position, "velocity": self.velocity, "time": float(self.t)}

    def render(self):
        return np.repeat(np.repeat(self._frame(), 2, 0), 2, 1)  # 24x24

    def reset(self, *, seed=None, options=None):
        _, info = super().reset(seed=seed)
        self.velocity, self.t = np.zeros(2), 0
        return self._obs(), info

    def step(self, action):
        before = self.position.copy()
        _, reward, terminated, truncated, info = super().step(action)
        self.velocity, self.t = self.position - before, self.t + 1
        return self._obs(), reward, terminated, truncated, info


if "DictPointGoal-v0" not in gym.registry:
    gym.register("DictPointGoal-v0", entry_point=DictPointGoal, max_episode_steps=25)
