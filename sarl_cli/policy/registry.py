"""The policy algorithms sarl knows: the one place that names them (cf. rl-zoo's ``ALGOS``).

Each entry gives the agent class's import path and the representation method it pairs with by
default (the paper's pairing). The module imports no torch, so the CLI and ``PolicyConfig`` can
list and validate algorithms cheaply; :meth:`AlgorithmEntry.load` imports the agent itself. An
agent class implements :class:`~sarl_cli.policy.agents.Agent`, including ``build`` (which checks
that a representation suits it) and ``env_actions``. Tests iterate over :data:`ALGORITHMS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module


@dataclass(frozen=True)
class AlgorithmEntry:
    """A registered algorithm.

    Attributes:
        name: the ``--algo`` value.
        entry_point: ``module:Class`` of its agent.
        default_method: the representation method it trains on by default.
        summary: one line for ``--help``.
    """

    name: str
    entry_point: str
    default_method: str
    summary: str

    def load(self) -> type:
        module, _, cls = self.entry_point.partition(":")
        return getattr(import_module(module), cls)


ALGORITHMS: dict[str, AlgorithmEntry] = {
    entry.name: entry
    for entry in (
        AlgorithmEntry(
            "td3", "sarl_cli.policy.td3:TD3", "sarl", "TD3 on latent actions (the paper's)"
        ),
        AlgorithmEntry("dqn", "sarl_cli.policy.dqn:DQN", "mdp-h", "DQN on env actions (baseline)"),
        AlgorithmEntry(
            "plan",
            "sarl_cli.policy.plan:LatentPlanner",
            "sarl",
            "value iteration in the learned latent MDP, 0 env steps (beyond the paper)",
        ),
    )
}
