"""The environments sarl knows: gymnasium ids, CLI presets, and their batched collectors.

Every env is a gymnasium env registered under ``sarl/``; a *preset* is a short CLI name for an id
plus the default dataset size of its recipe (``datasets/README.md``). ``sarl collect`` needs a
batched form of the env, found through the env's entry point in :data:`BATCHED_FACTORIES`.
Any other registered gymnasium id (``module:EnvId`` imports the module first) resolves too, and
is collected through gymnasium's vector envs with the frames recipe of
:mod:`sarl_cli.envs.third_party`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from sarl_cli.actions import ActionSpace
from sarl_cli.envs import dmc
from sarl_cli.envs.batched import BatchedEnv
from sarl_cli.envs.third_party import ObsSpec, gym_spec, make_env, split_module
from sarl_cli.errors import UsageError

MAZE_ENTRY_POINT = "sarl_cli.envs.maze_env:MazeEnv"
ROBOT_ENTRY_POINT = "sarl_cli.envs.robot_env:RobotEnv"


@dataclass(frozen=True)
class EnvEntry:
    """One registered gymnasium id: its entry point, fixed kwargs and time limit."""

    env_id: str
    entry_point: str
    kwargs: dict[str, Any]
    max_episode_steps: int


@dataclass(frozen=True)
class Preset:
    """A CLI name for a registered env, the size of its dataset recipe (``datasets/README.md``,
    the paper-scale dataset) and of ``sarl collect``'s default one."""

    name: str
    env_id: str
    recipe_samples: int
    description: str
    #: ``sarl collect``'s default size where it is not the recipe's: maze6's is sized so that
    #: the quickstart (collect, fit-repr, plot pca) takes minutes on 2 CPU cores.
    quick_samples: int | None = None

    @property
    def default_samples(self) -> int:
        """How many transitions ``sarl collect --env NAME`` collects without ``--samples``."""
        return self.quick_samples or self.recipe_samples


ENV_ENTRIES = (
    EnvEntry("sarl/Maze-v0", MAZE_ENTRY_POINT, {}, 200),
    EnvEntry("sarl/Maze6-v0", MAZE_ENTRY_POINT, {"size": 6, "n_actions": 4}, 100),
    EnvEntry("sarl/Maze14-v0", MAZE_ENTRY_POINT, {"size": 14, "n_actions": 8}, 200),
    EnvEntry(
        "sarl/Maze5Distractors-v0",
        MAZE_ENTRY_POINT,
        {"size": 5, "n_actions": 4, "n_distractors": 0, "target_color": "yellow"},
        100,
    ),
    EnvEntry("sarl/Robot3-v0", ROBOT_ENTRY_POINT, {"n_actions": 3}, 200),
    EnvEntry("sarl/Robot8-v0", ROBOT_ENTRY_POINT, {"n_actions": 8}, 200),
    EnvEntry("sarl/RobotContinuous-v0", ROBOT_ENTRY_POINT, {"continuous": True}, 200),
)

PRESETS = {
    p.name: p
    for p in (
        Preset("maze6", "sarl/Maze6-v0", 20_000, "6x6 open room, 4 actions", 5_000),
        Preset("maze14", "sarl/Maze14-v0", 50_000, "14x14 open room, 8 actions"),
        Preset(
            "maze5-distractors",
            "sarl/Maze5Distractors-v0",
            20_000,
            "5x5 open room, 4 actions, yellow target, 0-3 distractors (n_distractors)",
        ),
        Preset("robot3", "sarl/Robot3-v0", 20_000, "pybullet robot, 48x48 camera, 3 actions"),
        Preset("robot8", "sarl/Robot8-v0", 20_000, "pybullet robot, 48x48 camera, 8 actions"),
        Preset(
            "robot-continuous",
            "sarl/RobotContinuous-v0",
            20_000,
            "pybullet robot, 48x48 camera, (v, omega) in [-1, 1]^2",
        ),
    )
}


def _make_batched_maze(kwargs: dict[str, Any], n_envs: int, rng: np.random.Generator):
    from sarl_cli.envs.maze import BatchedMaze, MazeConfig

    return BatchedMaze(MazeConfig.from_kwargs(**kwargs), n_envs, rng)


def _make_batched_robot(kwargs: dict[str, Any], n_envs: int, rng: np.random.Generator):
    from sarl_cli.envs.robot import BatchedRobot
    from sarl_cli.envs.robot_config import RobotConfig

    return BatchedRobot(RobotConfig.from_kwargs(**kwargs), n_envs, rng)


#: entry point -> factory(kwargs, n_envs, rng) returning a :class:`BatchedEnv`.
BATCHED_FACTORIES: dict[str, Callable[..., Any]] = {
    MAZE_ENTRY_POINT: _make_batched_maze,
    ROBOT_ENTRY_POINT: _make_batched_robot,
}


def register_all() -> None:
    """Register every sarl env with gymnasium (idempotent)."""
    for entry in ENV_ENTRIES:
        if entry.env_id not in gym.registry:
            gym.register(
                id=entry.env_id,
                entry_point=entry.entry_point,
                kwargs=dict(entry.kwargs),
                max_episode_steps=entry.max_episode_steps,
            )


@dataclass(frozen=True)
class ResolvedEnv:
    """An env named on the command line, resolved to its id, full kwargs, time limit (None: the
    env's own) and how its observations become frames."""

    name: str
    env_id: str
    kwargs: dict[str, Any]
    max_episode_steps: int | None
    entry_point: str
    preset: Preset | None = field(default=None)
    obs: ObsSpec = field(default_factory=ObsSpec)

    @property
    def uses_batched_core(self) -> bool:
        """True for sarl's own envs used as they are: ``collect`` steps their batched core
        (the arrays of these datasets never depend on gymnasium's vector envs)."""
        return self.entry_point in BATCHED_FACTORIES and self.obs.is_plain

    def make_batched(self, n_envs: int, rng: np.random.Generator) -> BatchedEnv:
        """The batched form of this env, validating its kwargs."""
        factory = BATCHED_FACTORIES.get(self.entry_point)
        if factory is None:
            raise UsageError(f"env {self.env_id} has no batched collector in sarl")
        try:
            return factory(self.kwargs, n_envs, rng)
        except TypeError as exc:
            raise UsageError(f"bad env kwargs for {self.env_id}: {exc}") from None


def resolve_env(
    name: str, overrides: dict[str, Any] | None = None, obs: ObsSpec | None = None
) -> ResolvedEnv:
    """Resolve a preset name (``maze6``), a sarl id (``sarl/Maze6-v0``) or any registered
    gymnasium id (``CartPole-v1``, ``minigrid:MiniGrid-Empty-8x8-v0``) plus kwargs.

    A third-party env keeps its own conventions: its kwargs are the ones given (its registered
    defaults apply beneath them) and its time limit is its spec's, or ``max_episode_steps``.
    """
    obs = obs or ObsSpec()
    preset = PRESETS.get(name)
    env_id = preset.env_id if preset else name
    entry = next((e for e in ENV_ENTRIES if e.env_id == env_id), None)
    if entry is not None:
        kwargs = {**entry.kwargs, **(overrides or {})}
        steps = entry.max_episode_steps
        return ResolvedEnv(name, env_id, kwargs, steps, entry.entry_point, preset, obs)
    module, bare = split_module(env_id)
    if dmc.is_dmc(env_id):
        dmc.prepare()  # registers the suite's ids
    if module is None and (env_id.startswith("sarl/") or bare not in gym.registry):
        known = ", ".join([*PRESETS, *(e.env_id for e in ENV_ENTRIES)])
        raise UsageError(
            f"unknown env {name!r}; known: {known}, or a registered gymnasium id "
            "(module:EnvId imports the module first, e.g. minigrid:MiniGrid-Empty-8x8-v0)"
        )
    spec = gym_spec(env_id)
    kwargs = dict(overrides or {})
    steps = kwargs.get("max_episode_steps", spec.max_episode_steps)
    entry_point = spec.entry_point if isinstance(spec.entry_point, str) else repr(spec.entry_point)
    return ResolvedEnv(name, env_id, kwargs, steps, entry_point, None, obs)


def short_name(env_id: str) -> str:
    """The preset name of ``env_id`` (``maze6``), else the id without module and namespace
    (``Maze-v0``, ``MiniGrid-Empty-8x8-v0``, ``Pong-v5``)."""
    for preset in PRESETS.values():
        if preset.env_id == env_id:
            return preset.name
    return split_module(env_id)[1].rsplit("/", 1)[-1]


def _entry_point(env_id: str) -> str | None:
    """The entry point (the env family) of a registered id, None for unknown ids."""
    return next((e.entry_point for e in ENV_ENTRIES if e.env_id == env_id), None)


def is_grid_maze(env_id: str) -> bool:
    """True for the grid mazes, whose ground truth starts with the agent's (row, col) cell."""
    return _entry_point(env_id) == MAZE_ENTRY_POINT


def env_action_space(env: ResolvedEnv) -> ActionSpace:
    """The actions ``env`` takes once built with its frames recipe (as every stage builds it);
    a space sarl cannot use is one line."""
    built = make_env(env.env_id, env.kwargs, env.obs)
    try:
        return ActionSpace.from_gym(built.action_space, env.env_id)
    finally:
        built.close()


def action_names(env_id: str, actions: int | ActionSpace) -> list[str]:
    """Names of an env's discrete actions (``N``, ``forward``..., else their indices), or of a
    box's dimensions (``v``, ``omega`` on the robot, else ``a0``, ``a1``...).

    ``actions`` is K, the number of discrete actions, or the env's :class:`ActionSpace`.
    """
    space = actions if isinstance(actions, ActionSpace) else ActionSpace.discrete(actions)
    family = _entry_point(env_id)
    if not space.is_discrete:
        if family == ROBOT_ENTRY_POINT:
            from sarl_cli.envs.robot_drive import CONTINUOUS_ACTION_NAMES

            return list(CONTINUOUS_ACTION_NAMES)
        return [f"a{i}" for i in range(space.dim)]
    n_actions = space.n
    if family == ROBOT_ENTRY_POINT:
        from sarl_cli.envs.robot_drive import ACTION_SETS

        return [name for name, _, _ in ACTION_SETS[n_actions]]
    if family == MAZE_ENTRY_POINT:
        from sarl_cli.envs.maze_config import ACTION_NAMES

        return list(ACTION_NAMES[:n_actions])
    return [str(a) for a in range(n_actions)]


def probe_targets(env_id: str, states: np.ndarray) -> np.ndarray:
    """The ground truth a linear probe of the latent state should recover: the state itself
    on mazes; on the robot, the heading as (cos, sin), since the angle wraps at ±pi."""
    if _entry_point(env_id) == ROBOT_ENTRY_POINT:
        from sarl_cli.envs.robot import probe_features

        return probe_features(states)
    return states
