"""The policy algorithms sarl knows: the one place that names them (cf. rl-zoo's ``ALGOS``).

Each entry gives the agent class's import path, the representation method it pairs with by
default (the paper's pairing) and the kinds of env actions it can take. The module imports no
torch, so the CLI and ``PolicyConfig`` can list and validate algorithms cheaply, and the
policy stage can refuse an env whose actions an algorithm cannot take before it writes
anything; :meth:`AlgorithmEntry.load` imports the agent itself. An agent class implements
:class:`~sarl_cli.policy.agents.Agent`, including ``build`` (which checks that a
representation suits it) and ``env_actions``. Tests iterate over :data:`ALGORITHMS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
from importlib.util import find_spec

from sarl_cli.actions import ActionSpace
from sarl_cli.errors import UsageError

#: The kinds of env actions an algorithm may take (:attr:`ActionSpace.is_discrete` or not).
DISCRETE, BOX = "discrete", "box"


@dataclass(frozen=True)
class AlgorithmEntry:
    """A registered algorithm.

    Attributes:
        name: the ``--algo`` value.
        entry_point: ``module:Class`` of its agent.
        default_method: the representation method it trains on by default.
        summary: one line for ``--help``.
        actions: the kinds of env actions it takes (:data:`DISCRETE`, :data:`BOX`).
    """

    name: str
    entry_point: str
    default_method: str
    summary: str
    actions: tuple[str, ...] = (DISCRETE,)

    def load(self) -> type:
        module, _, cls = self.entry_point.partition(":")
        return getattr(import_module(module), cls)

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
            "sarl_cli.policy.td3:TD3",
            "sarl",
            "TD3 on latent actions (the paper's), decoded by δ_d: argmax, or clipped to a box",
            (DISCRETE, BOX),
        ),
        AlgorithmEntry("dqn", "sarl_cli.policy.dqn:DQN", "mdp-h", "DQN on env actions (baseline)"),
        AlgorithmEntry(
            "plan",
            "sarl_cli.policy.plan:LatentPlanner",
            "sarl",
            "value iteration in the learned latent MDP, 0 env steps (beyond the paper)",
        ),
        AlgorithmEntry(
            "td3-raw",
            "sarl_cli.policy.td3_raw:TD3Raw",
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
        "sarl_cli.policy.sb3_agent:SB3Agent",
        "mdp-h" if env_actions else "sarl",
        "stable-baselines3's " + name.removeprefix(SB3_PREFIX),
        (DISCRETE,) if env_actions else (DISCRETE, BOX),
    )
