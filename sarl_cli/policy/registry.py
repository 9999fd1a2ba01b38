"""The policy algorithms sarl knows: the one place that names them (cf. rl-zoo's ``ALGOS``).

Each entry gives the agent class's import path, the runner that trains a group of its seeds
(the RL loop, or one beside it: planning, SB3), the representation method it pairs with by
default (the paper's pairing) and the kinds of env actions it can take. The module imports no
torch, so the CLI and ``PolicyConfig`` can list and validate algorithms cheaply, and the
policy stage can refuse an env whose actions an algorithm cannot take before it writes
anything; :meth:`AlgorithmEntry.load` imports the agent itself. An agent class implements
:class:`~sarl_cli.policy.agents.Agent`, including ``build`` (which checks that a
representation suits it) and ``env_actions``. Tests iterate over :data:`ALGORITHMS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import import_module
from importlib.util import find_spec
from typing import Any

from sarl_cli.actions import ActionSpace
from sarl_cli.errors import UsageError

#: The kinds of env actions an algorithm may take (:attr:`ActionSpace.is_discrete` or not).
DISCRETE, BOX = "discrete", "box"
#: The runner of RL learners: the seed-group engine's training loop.
RL_LOOP = "sarl_cli.policy.engine.loop:train_group"


def _imported(path: str) -> Any:
    """The object ``module:name`` names, imported on first use."""
    module, _, name = path.partition(":")
    return getattr(import_module(module), name)


@dataclass(frozen=True)
class AlgorithmEntry:
    """A registered algorithm.

    Attributes:
        name: the ``--algo`` value.
        entry_point: ``module:Class`` of its agent.
        default_method: the representation method it trains on by default.
        summary: one line for ``--help``.
        actions: the kinds of env actions it takes (:data:`DISCRETE`, :data:`BOX`).
        runner: ``module:function`` that trains a group of its seeds from their jobs.
        from_dataset: it learns from a dataset (``--data``), taking no env step (planning).
    """

    name: str
    entry_point: str
    default_method: str
    summary: str
    actions: tuple[str, ...] = (DISCRETE,)
    runner: str = RL_LOOP
    from_dataset: bool = False

    def load(self) -> type:
        """The agent class."""
        return _imported(self.entry_point)

    def load_runner(self) -> Callable[..., list[dict[str, Any]]]:
        """The function that trains a group of this algorithm's seeds (its jobs, then the
        ``on_progress``, ``on_eval`` and ``on_status`` callbacks), returning each seed's final
        checkpoint metadata."""
        return _imported(self.runner)

    def help(self) -> str:
        """``name (discrete actions): summary``, the entry's part of ``--algo``'s help."""
        return f"{self.name} ({' or '.join(self.actions)} actions): {self.summary}"

    def check_actions(self, space: ActionSpace, env_id: str) -> None:
        """Refuse, in one line, an env whose actions this algorithm cannot take, naming the
        algorithms that can."""
        kind = DISCRETE if space.is_discrete else BOX
        if kind in self.actions:
            return
        others = ", ".join(e.name for e in ALGORITHMS.values() if kind in e.actions)
        raise UsageError(
            f"--algo {self.name} takes {' or '.join(self.actions)} actions; {env_id} has "
            f"{space.describe()} (use --algo {others})"
        )


ALGORITHMS: dict[str, AlgorithmEntry] = {
    entry.name: entry
    for entry in (
        AlgorithmEntry(
            "td3",
            "sarl_cli.policy.agents.td3:TD3",
            "sarl",
            "TD3 on latent actions (the paper's), decoded by δ_d: argmax, or clipped to a box",
            (DISCRETE, BOX),
        ),
        AlgorithmEntry(
            "sac",
            "sarl_cli.policy.agents.sac:SAC",
            "sarl",
            "SAC with the automatic entropy temperature, on latent actions decoded by δ_d as "
            "TD3's, or without an action encoder in the env's box rescaled (beyond the paper)",
            (DISCRETE, BOX),
        ),
        AlgorithmEntry(
            "dqn", "sarl_cli.policy.agents.dqn:DQN", "mdp-h", "DQN on env actions (baseline)"
        ),
        AlgorithmEntry(
            "plan",
            "sarl_cli.policy.agents.plan:LatentPlanner",
            "sarl",
            "value iteration in the learned latent MDP, 0 env steps (beyond the paper)",
            runner="sarl_cli.policy.runners.planning:plan_group",
            from_dataset=True,
        ),
        AlgorithmEntry(
            "td3-raw",
            "sarl_cli.policy.agents.td3_raw:TD3Raw",
            "mdp-h",
            "TD3 on latent states acting in the env's own box (tanh actor scaled to it), "
            "without an action representation (baseline)",
            (BOX,),
        ),
    )
}


#: ``--algo sb3:NAME``: the stable-baselines3 algorithm class NAME on the latent MDP.
SB3_PREFIX = "sb3:"
#: What ``--algo sb3:NAME`` says when stable-baselines3 is not installed.
SB3_MISSING = "needs stable-baselines3: pip install 'sarl[sb3]'"
#: SB3 algorithms that pick among discrete env actions themselves (no latent actions).
SB3_ENV_ACTION_ALGOS = frozenset({"DQN", "QRDQN"})


def is_sb3(name: str) -> bool:
    return name.startswith(SB3_PREFIX)


def picks_env_actions(name: str) -> bool:
    """An SB3 algorithm that takes the env's discrete actions, not latent ones (DQN)."""
    return name.removeprefix(SB3_PREFIX) in SB3_ENV_ACTION_ALGOS


def algorithm(name: str) -> AlgorithmEntry:
    """The entry of ``--algo name``: a registered algorithm, or ``sb3:NAME`` (refused in one
    line when stable-baselines3 is not installed, before any work)."""
    if name in ALGORITHMS:
        return ALGORITHMS[name]
    if not is_sb3(name):
        known = ", ".join([*ALGORITHMS, SB3_PREFIX + "NAME"])
        raise UsageError(f"unknown algo {name!r}; known: {known}")
    if not name.removeprefix(SB3_PREFIX).isidentifier():
        raise UsageError(f"--algo {name}: NAME must be an SB3 algorithm class, e.g. sb3:PPO")
    if find_spec("stable_baselines3") is None:
        raise UsageError(f"--algo {name} {SB3_MISSING}")
    env_actions = picks_env_actions(name)
    return AlgorithmEntry(
        name,
        "sarl_cli.policy.agents.sb3:SB3Agent",
        "mdp-h" if env_actions else "sarl",
        "stable-baselines3's " + name.removeprefix(SB3_PREFIX),
        (DISCRETE,) if env_actions else (DISCRETE, BOX),
        runner="sarl_cli.policy.runners.sb3:run_sb3_group",
    )


def make_agent(config, rep, action_space: ActionSpace, device, seeds) -> Any:
    """The registered agent of ``config.algo`` (a ``PolicyConfig``), built on the
    representation ``rep`` to act in the env's ``action_space`` (one line if the algorithm
    cannot take those actions), a member per seed."""
    entry = algorithm(config.algo)
    entry.check_actions(action_space, rep.metadata["env_id"])
    return entry.load().build(config, rep, action_space, device, list(seeds))
