"""The paper's settings (Tables 1 and 2, and its definitions), and every way sarl departs from
them: the one list a report's header states.

:data:`PAPER_SETTINGS` maps a config field to the paper's value; a default that differs must
have an entry in :data:`DEVIATIONS` saying what sarl does and why (a test holds the two
together, so a changed default cannot go unstated). Departures that are not a setting (a loss,
a normaliser) are listed too, under a name of their own. :data:`SCALE_DEVIATIONS` holds the
settings a reproduction scale changes on one env, by the name its scale file gives them, with
the measurements behind each.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Deviation:
    """A departure from the paper: ``what`` sarl does instead, and ``why``."""

    what: str
    why: str


@dataclass(frozen=True)
class SettingDeviation:
    """Policy settings a scale uses in place of the paper's on an env, for every policy group
    of ``algos`` (every algorithm where None): what they change and why (``description``), and
    what a reader must weigh in a verdict they touch (``caveat``, stated beside it)."""

    description: str
    settings: tuple[tuple[str, str | float | int | bool], ...]
    algos: tuple[str, ...] | None = None
    caveat: str | None = None

    def applies_to(self, algo: str) -> bool:
        return self.algos is None or algo in self.algos


#: ``"repr.<field>"`` (ReprConfig) or ``"policy.<field>"`` (PolicyConfig) -> the paper's value.
PAPER_SETTINGS: dict[str, object] = {
    # Table 1
    "repr.latent_dim": 10,
    "repr.action_dim": 5,
    "repr.lr": 5e-4,
    "repr.batch_size": 256,
    "repr.epochs": 100,
    "repr.patience": 0,  # the paper trains every epoch
    "repr.hinge": 1.0,
    "repr.squared": False,  # Euclidean norms (Eq. 8-13)
    "repr.encoder": "paper",
    # Table 2
    "policy.lr": 5e-4,
    "policy.batch_size": 64,
    "policy.epsilon": 0.25,
    "policy.exploration_noise": 0.35,
    "policy.double_q": False,  # the paper's DQN (Mnih et al. 2015)
    "policy.preact_penalty": 0.0,  # the paper's TD3 (Fujimoto et al. 2018)
    "policy.latent_action_decoding": "decoder",  # argmax δ_d(ā)
    "policy.eval_epsilon": 0.0,  # greedy evaluation
}

#: Every departure of sarl's defaults and definitions from the paper, by name.
DEVIATIONS: dict[str, Deviation] = {
    "repr.patience": Deviation(
        "sarl and mdp-h stop early (patience 5 epochs, a held-out loss falling by less than 15% "
        "counts as no improvement) and keep their best epoch's weights",
        "their held-out probe R² is level long before 100 epochs (benchmarks/"
        "early_stopping.py); the reproduction pins patience 0, the paper's",
    ),
    "dqn.loss": Deviation(
        "DQN minimises the Huber loss of the TD error",
        "the paper names DQN (Mnih et al. 2015), whose clipped error is the Huber loss",
    ),
    "dqn.target": Deviation(
        "DQN's target network is Polyak-averaged (τ 0.005) at every update, as TD3's are",
        "the paper gives no target-update period; one τ for both algorithms",
    ),
    "maze.reward_normaliser": Deviation(
        "the maze reward's distance penalty divides the Manhattan distance by the largest one "
        "in the maze (d ∈ [0, 1]; on maze14 a step can cost up to −1)",
        "the paper says 'normalized over the number of cells', which leaves the unit open",
    ),
}


#: The deviations a scale file names (``deviations = [...]`` of an env). Measured on the robot
#: scale: at Table 2's 5e-4 oracle DQN's mean Q on robot8 climbs past 1.0, the largest possible
#: value, and its success falls from a peak of 0.68 to 0.24; at 1e-4 it stays at 0.71 and
#: success rises to 0.78 (``examples/value_drift.py``, ``examples/greedy_actions.py``).
SCALE_DEVIATIONS: dict[str, SettingDeviation] = {
    "robot8-dqn-lr": SettingDeviation(
        "a learning rate of 1e-4 in place of Table 2's 5e-4, because at 5e-4 oracle DQN's values "
        "climb past the largest possible one and its success falls after its peak",
        (("lr", 1e-4),),
        algos=("dqn",),
    ),
    "robot8-eval-epsilon": SettingDeviation(
        "ε-greedy evaluations at ε = 0.05 (Mnih et al. 2015) in place of greedy ones, because "
        "greedy policies on robot8 loop between an action and its exact reverse (when this was "
        "chosen, at the one-seed robot scale of sarl 0.1: oracle DQN's greedy success 0.78 at "
        "40k steps, its own ε = 0.25 training episodes 0.99 over their last 10k); chosen after "
        "the greedy calibration failed and claim 5's statistic was measured, which that "
        "statistic (success over training episodes) does not depend on; the greedy calibration "
        "variant measures it again at this scale",
        (("eval_epsilon", 0.05),),
        caveat="the ε-greedy evaluations the header names were chosen after the greedy "
        "calibration failed and after this statistic was measured; the statistic reads training "
        "episodes, not evaluations, so the protocol decides only whether the claim gets a "
        "verdict",
    ),
}


def default_settings() -> dict[str, object]:
    """sarl's defaults for every key of :data:`PAPER_SETTINGS` (``repr.patience`` for the
    paper's method, sarl)."""
    from sarl_cli.policy.config import PolicyConfig
    from sarl_cli.repr_config import ReprConfig

    configs = {"repr": ReprConfig(method="sarl").to_dict(), "policy": PolicyConfig().to_dict()}
    return {key: configs[key.split(".")[0]][key.split(".")[1]] for key in PAPER_SETTINGS}


def undeclared_deviations() -> list[str]:
    """The settings whose default differs from the paper's without a :data:`DEVIATIONS` entry,
    and the entries for settings that no longer differ (both must be empty)."""
    defaults = default_settings()
    differ = {key for key, value in PAPER_SETTINGS.items() if defaults[key] != value}
    declared = {key for key in DEVIATIONS if key in PAPER_SETTINGS}
    return sorted(differ - declared) + sorted(f"stale: {key}" for key in declared - differ)
