"""A reproduction scale: what it runs and how big, read from a TOML file of numbers and names.

The scales shipped with sarl are ``scales/<name>.toml`` beside this module; ``--scale`` takes
one of their names or the path of a file of the same shape. Groups and deviations are named in
the file and defined in code (:mod:`sarl_cli.experiments.groups`, :mod:`sarl_cli.paper`), so a
file holds no prose but its cost, and a name it does not know is an error that says which.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from sarl_cli.errors import UsageError
from sarl_cli.paper import SCALE_DEVIATIONS, SettingDeviation
from sarl_cli.repr_config import ENCODER_NAMES, LEARNED_METHODS

#: The group families a scale's env may name (:mod:`sarl_cli.experiments.groups` builds them).
GROUP_FAMILIES = (
    "paper",
    "reference",
    "oracle-curve",
    "calibration-variants",
    "remedy",
    "sensitivity",
    "continuous",
    "controls",
    "symmetric-tuning",
)
ENV_KEYS = {
    "samples",
    "epochs",
    "repr_seeds",
    "policy_steps",
    "groups",
    "oracle_curve_steps",
    "unseen_distractors",
    "deviations",
    "method_seeds",
    "id",
    "pixels",
    "obs_size",
    "frame_stack",
    "action_repeat",
    "encoder",
}
SCALE_KEYS = {"cost", "policy_seeds", "evals_per_run", "eval_episodes", "repr_envs", "env"}


@dataclass(frozen=True)
class EnvPlan:
    """One env of a scale: its sizes, the group families it runs, and its deviations."""

    samples: int  # dataset transitions
    epochs: int  # representation epochs
    repr_seeds: int  # seeds per method, where the scale compares all five methods on it
    policy_steps: int  # env steps per policy seed
    groups: tuple[str, ...]
    #: The oracle calibration's env steps per seed beyond the budget (``oracle-curve``): the
    #: measured curve that says how many steps would decide.
    oracle_curve_steps: int | None = None
    #: Unseen-distractor counts the paper's groups also run with (the first is the env's own).
    unseen_distractors: tuple[int, ...] = ()
    deviations: tuple[str, ...] = ()
    #: Methods with fewer seeds than ``repr_seeds`` (a budget's choice; the report says so).
    method_seeds: dict[str, int] = field(default_factory=dict)
    #: The ``--env`` the env's commands take, where not the table's name (which names its
    #: files): a gymnasium id such as ``dm_control/cartpole-swingup-v0``.
    id: str | None = None
    #: The frames recipe ``collect`` takes (``--pixels``, ``--obs-size``, ``--frame-stack``,
    #: ``--action-repeat``; None: collect's default for the env).
    pixels: bool = False
    obs_size: int | None = None
    frame_stack: int = 1
    action_repeat: int | None = None
    #: φ_e's architecture (``ReprConfig.encoder``; None: the paper's).
    encoder: str | None = None

    def seeds_of(self, method: str) -> int:
        return self.method_seeds.get(method, self.repr_seeds)


@dataclass(frozen=True)
class Scale:
    """How big each experiment is; everything else is the paper's defaults."""

    name: str
    cost: str  # measured or estimated wall time, for --help and the report
    policy_seeds: int
    evals_per_run: int  # evaluations over a policy run
    eval_episodes: int
    env_plans: dict[str, EnvPlan]
    #: The envs that get the five-method comparison; the others fit only what policies need.
    repr_envs: tuple[str, ...] = ()
    source: Path | None = field(default=None, compare=False)

    @property
    def envs(self) -> tuple[str, ...]:
        return tuple(self.env_plans)

    def plan(self, env: str) -> EnvPlan:
        return self.env_plans[env]

    def runs(self, env: str, family: str) -> bool:
        return env in self.env_plans and family in self.env_plans[env].groups

    def deviations(self, env: str) -> tuple[SettingDeviation, ...]:
        plan = self.env_plans.get(env)
        return tuple(SCALE_DEVIATIONS[name] for name in plan.deviations) if plan else ()

    def dqn_deviation(self, env: str) -> SettingDeviation | None:
        """The deviation of ``env``'s DQN training (``algos`` naming DQN), if any."""
        found = [d for d in self.deviations(env) if d.algos and "dqn" in d.algos]
        return found[0] if found else None

    def deviation_settings(self, env: str, algo: str) -> tuple:
        """Every deviation's settings for ``algo`` on ``env``, in order."""
        return tuple(
            item for d in self.deviations(env) if d.applies_to(algo) for item in d.settings
        )


def shipped_scales() -> dict[str, Path]:
    """The scales that ship with sarl, by name."""
    folder = resources.files("sarl_cli.experiments") / "scales"
    return {Path(p.name).stem: Path(str(p)) for p in folder.iterdir() if p.name.endswith(".toml")}


SCALE_ORDER = (
    "smoke", "quick", "decisive", "robot", "sensitivity", "continuous", "dmc", "paper"
)  # fmt: skip


def scale_names() -> list[str]:
    """The shipped scales, smallest first as the README lists them, then any others."""
    names = shipped_scales()
    return [n for n in SCALE_ORDER if n in names] + sorted(set(names) - set(SCALE_ORDER))


def load_scale(name_or_path: str | Path) -> Scale:
    """A shipped scale by name, or a scale file by path; a one-line UsageError otherwise."""
    shipped = shipped_scales()
    path = shipped.get(str(name_or_path)) or Path(name_or_path)
    if not path.is_file():
        raise UsageError(
            f"--scale {name_or_path}: neither a scale of sarl's ({', '.join(scale_names())}) "
            "nor a scale file"
        )
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"scale file {path}: not TOML ({exc})") from None
    name = path.stem
    try:
        return _parse(name, data, path)
    except (KeyError, TypeError, ValueError) as exc:
        raise UsageError(f"scale file {path}: {exc}") from None


def _parse(name: str, data: dict, path: Path) -> Scale:
    unknown = set(data) - SCALE_KEYS
    if unknown:
        raise ValueError(f"unknown keys {sorted(unknown)} (known: {sorted(SCALE_KEYS)})")
    envs = data.get("env")
    if not isinstance(envs, dict) or not envs:
        raise ValueError("no [env.<name>] tables")
    plans = {env: _env_plan(env, table) for env, table in envs.items()}
    repr_envs = tuple(data.get("repr_envs", ()))
    if stray := set(repr_envs) - set(plans):
        raise ValueError(f"repr_envs {sorted(stray)} have no [env.<name>] table")
    return Scale(
        name=name,
        cost=str(data["cost"]),
        policy_seeds=_count(data, "policy_seeds"),
        evals_per_run=_count(data, "evals_per_run"),
        eval_episodes=_count(data, "eval_episodes"),
        env_plans=plans,
        repr_envs=repr_envs,
        source=path,
    )


def _count(table: dict, key: str) -> int:
    value = table[key]
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{key} must be a positive integer, not {value!r}")
    return value


def _env_plan(env: str, table: dict) -> EnvPlan:
    unknown = set(table) - ENV_KEYS
    if unknown:
        raise ValueError(f"[env.{env}]: unknown keys {sorted(unknown)} (known: {sorted(ENV_KEYS)})")
    groups = tuple(table["groups"])
    if bad := [g for g in groups if g not in GROUP_FAMILIES]:
        raise ValueError(f"[env.{env}]: unknown groups {bad} (known: {', '.join(GROUP_FAMILIES)})")
    deviations = tuple(table.get("deviations", ()))
    if bad := [d for d in deviations if d not in SCALE_DEVIATIONS]:
        known = ", ".join(SCALE_DEVIATIONS)
        raise ValueError(f"[env.{env}]: unknown deviations {bad} (known: {known})")
    curve = table.get("oracle_curve_steps")
    if ("oracle-curve" in groups) != (curve is not None):
        raise ValueError(f"[env.{env}]: the oracle-curve group and oracle_curve_steps go together")
    for family in ("calibration-variants", "symmetric-tuning"):
        if family in groups and not any(
            SCALE_DEVIATIONS[d].algos and "dqn" in SCALE_DEVIATIONS[d].algos for d in deviations
        ):
            raise ValueError(f"[env.{env}]: {family} needs a DQN deviation")
    method_seeds = dict(table.get("method_seeds", {}))
    if bad := set(method_seeds) - set(LEARNED_METHODS):
        raise ValueError(f"[env.{env}]: method_seeds names unknown methods {sorted(bad)}")
    for method in method_seeds:
        _count(method_seeds, method)
    optional = {key: _count(table, key) for key in ("obs_size", "action_repeat") if key in table}
    if not isinstance(table.get("pixels", False), bool):
        raise ValueError(f"[env.{env}]: pixels must be true or false")
    if "encoder" in table and table["encoder"] not in ENCODER_NAMES:
        raise ValueError(f"[env.{env}]: encoder must be one of {', '.join(ENCODER_NAMES)}")
    return EnvPlan(
        samples=_count(table, "samples"),
        epochs=_count(table, "epochs"),
        repr_seeds=_count(table, "repr_seeds"),
        policy_steps=_count(table, "policy_steps"),
        groups=groups,
        oracle_curve_steps=None if curve is None else _count(table, "oracle_curve_steps"),
        unseen_distractors=tuple(int(n) for n in table.get("unseen_distractors", ())),
        deviations=deviations,
        method_seeds=method_seeds,
        id=str(table["id"]) if "id" in table else None,
        pixels=table.get("pixels", False),
        frame_stack=_count(table, "frame_stack") if "frame_stack" in table else 1,
        encoder=table.get("encoder"),
        **optional,
    )
