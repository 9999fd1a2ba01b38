"""The policy groups a scale names, by family: what each family runs on an env.

A group is one run folder of policy seeds, an algorithm on a representation of an env. The
families (``groups = [...]`` of a scale's env) are:

- ``paper``: TD3 on sarl against DQN on mdp-h, the paper's pairings, and the latent plan on
  sarl beside them; with unseen distractors, TD3 and the plan again at each count;
- ``reference``: DQN on the oracle (the true state) and random references, the calibration;
- ``oracle-curve``: the oracle calibration again for ``oracle_curve_steps``, beyond the budget;
- ``calibration-variants``: the oracle calibration with :data:`CALIBRATION_VARIANTS`' settings
  in place of the scale's deviation, its evidence;
- ``remedy``: TD3 with each latent-action coverage remedy of :data:`REMEDIES`;
- ``sensitivity``: claim 2's comparison with one setting changed at a time
  (:data:`SENSITIVITY`);
- ``continuous``: :data:`CONTINUOUS_GROUPS`, on an env with a box of actions;
- ``controls``: what a TD3-against-DQN verdict is made of: DQN on sarl's φ_e (the state space
  TD3 acts in, without its action space) and TD3 with latent actions on the oracle (the action
  space, on the true state, beside the oracle DQN calibration);
- ``symmetric-tuning``: where the scale's DQN deviates from Table 2, the pairing at Table 2's
  settings (DQN on mdp-h without the deviation) and at the tuned one (TD3 on sarl with the
  DQN deviation's settings), so both algorithms are compared at one setting.
"""

from __future__ import annotations

from dataclasses import dataclass

from sarl_cli.paper import PAPER_SETTINGS
from sarl_cli.policy.registry import ALGORITHMS
from sarl_cli.repr_config import REFERENCE_METHODS

#: PolicyConfig fields and their typed values, as a group or a deviation sets them.
Settings = tuple[tuple[str, str | float | int | bool], ...]

#: The algorithms of the reproduction's discrete-action groups, named: the paper's latent TD3
#: and its DQN baseline, and the latent plan (beyond the paper). An algorithm registered later
#: (sac) changes no scale; a scale of its own names it.
REPRODUCED_ALGOS = ("td3", "dqn", "plan")
#: Each one's representation, the paper's pairing (td3: sarl, dqn: mdp-h), and the latent plan
#: on sarl's learned MDP.
POLICY_METHOD = {name: ALGORITHMS[name].default_method for name in REPRODUCED_ALGOS}
#: The algorithms that run again with unseen distractors: the paper's claim is the latent
#: TD3's; the plan costs no env step.
UNSEEN_DISTRACTOR_ALGOS = ("td3", "plan")
REFERENCE_ALGO = "dqn"
#: Latent TD3 on sarl, TD3 in the env's own box on mdp-h's latent states, TD3 on the oracle's
#: true state (the calibration), and SAC in sarl's latent actions (the agent family of the
#: published pixel-based scores, CURL's and DrQ's, beside the same TD3).
CONTINUOUS_GROUPS = (("td3", "sarl"), ("td3-raw", "mdp-h"), ("td3", "oracle"), ("sac", "sarl"))
REMEDIES: dict[str, Settings] = {"nearest-code": (("latent_action_decoding", "nearest-code"),)}
#: The oracle calibration at other settings: what would let the budget suffice, and (``greedy``)
#: the scale's own settings evaluated greedily, as Table 2 does, where a deviation evaluates
#: otherwise: whether a verdict depends on that protocol.
CALIBRATION_VARIANTS: dict[str, tuple[str, Settings]] = {
    "table2-lr": ("Table 2's learning rate of 5e-4", (("lr", 5e-4),)),
    "double-q": (
        "the Double DQN target (beyond the paper) at Table 2's learning rate",
        (("lr", 5e-4), ("double_q", True)),
    ),
    "greedy": ("greedy evaluations (Table 2's protocol)", (("eval_epsilon", 0.0),)),
}
#: One TD3 or DQN setting changed from the paper's groups (σ 0.35, 1000 start steps, ε 0.25).
#: λ = 0.1 puts the pre-tanh penalty of a saturated actor (pre-tanh ≈ 3) at the scale of its
#: Q-gradient.
SENSITIVITY: dict[str, tuple[str, Settings]] = {
    "sigma0.1": ("td3", (("exploration_noise", 0.1),)),
    "sigma0.2": ("td3", (("exploration_noise", 0.2),)),
    "start100": ("td3", (("start_steps", 100),)),
    "preact0.1": ("td3", (("preact_penalty", 0.1),)),
    "epsilon0.1": ("dqn", (("epsilon", 0.1),)),
}


@dataclass(frozen=True)
class PolicyGroup:
    """One run folder of policy seeds: an algorithm on a representation of an env.

    ``role`` is ``paper``, ``reference``, ``curve`` (the oracle beyond the budget, for
    ``steps``), ``beyond`` (a remedy, with its ``settings``), ``sensitivity`` (``remedy`` tags
    it and the remedies) or ``continuous``.
    """

    env: str
    algo: str
    method: str
    distractors: int | None = None
    settings: Settings = ()
    role: str = "paper"
    remedy: str | None = None
    steps: int | None = None  # env steps per seed, where not the scale's budget for the env

    @property
    def name(self) -> str:
        """``<env>[-d<n>]-<algo>-<method>[-<remedy>][-<steps>steps]``, the run folder's name."""
        tag = self.env if self.distractors is None else f"{self.env}-d{self.distractors}"
        remedy = f"-{self.remedy}" if self.remedy else ""
        steps = f"-{self.steps}steps" if self.steps else ""
        return f"{tag}-{self.algo}-{self.method}{remedy}{steps}"


def paper_group(env: str, algo: str, distractors: int | None = None, **kwargs) -> PolicyGroup:
    """The paper's group of ``algo`` on ``env`` (its default representation), or another."""
    kwargs.setdefault("method", POLICY_METHOD[algo])
    return PolicyGroup(env, algo, distractors=distractors, **kwargs)


def oracle_group(env: str, distractors: int | None = None) -> PolicyGroup:
    """The oracle DQN calibration group of ``env``."""
    return paper_group(env, REFERENCE_ALGO, distractors, method="oracle", role="reference")


def oracle_curve(env: str, distractors: int | None, steps: int) -> PolicyGroup:
    """The oracle's calibration run for ``steps`` beyond the budget."""
    return paper_group(env, REFERENCE_ALGO, distractors, method="oracle", role="curve", steps=steps)


def calibration_variant(env: str, distractors: int | None, tag: str) -> PolicyGroup:
    """The oracle calibration with :data:`CALIBRATION_VARIANTS`' settings of ``tag``."""
    settings = CALIBRATION_VARIANTS[tag][1]
    return paper_group(
        env,
        REFERENCE_ALGO,
        distractors,
        method="oracle",
        settings=settings,
        role="reference",
        remedy=tag,
    )


def sensitivity_groups(env: str) -> list[PolicyGroup]:
    """Claim 2's comparison with one setting changed at a time (:data:`SENSITIVITY`)."""
    return [
        paper_group(env, algo, settings=settings, role="sensitivity", remedy=tag)
        for tag, (algo, settings) in SENSITIVITY.items()
    ]


def controls(env: str) -> list[PolicyGroup]:
    """DQN on sarl's φ_e and TD3 with latent actions on the oracle."""
    return [
        PolicyGroup(env, "dqn", "sarl", role="control"),
        PolicyGroup(env, "td3", "oracle", role="control"),
    ]


def symmetric_tuning(env: str, dqn_settings: Settings) -> list[PolicyGroup]:
    """DQN on mdp-h at Table 2's settings (the scale's DQN deviation undone), and TD3 on sarl
    with the deviation's settings: with the paper's groups, each pairing at one setting."""
    table2 = tuple((key, PAPER_SETTINGS[f"policy.{key}"]) for key, _ in dqn_settings)
    return [
        paper_group(env, "dqn", settings=table2, role="tuning", remedy="table2"),
        paper_group(env, "td3", settings=dqn_settings, role="tuning", remedy="tuned"),
    ]


def env_groups(
    env: str,
    families: tuple[str, ...],
    distractors: tuple[int, ...] = (),
    curve_steps: int | None = None,
    dqn_settings: Settings = (),
    eval_epsilon: float = 0.0,
) -> list[PolicyGroup]:
    """Every group of the ``families`` an env runs, in the order the families are named;
    ``dqn_settings`` are those of the scale's DQN deviation on the env, if any, and
    ``eval_epsilon`` the ε its oracle is evaluated at (the greedy calibration variant runs only
    where it is not 0)."""
    counts = distractors or (None,)
    build = {
        "paper": lambda: [
            paper_group(env, algo, n)
            for n in counts
            for algo in POLICY_METHOD
            if not n or algo in UNSEEN_DISTRACTOR_ALGOS
        ],
        "reference": lambda: [
            paper_group(env, REFERENCE_ALGO, counts[0], method=m, role="reference")
            for m in REFERENCE_METHODS
        ],
        "oracle-curve": lambda: [oracle_curve(env, counts[0], curve_steps)],
        "calibration-variants": lambda: [
            calibration_variant(env, counts[0], tag)
            for tag in CALIBRATION_VARIANTS
            if tag != "greedy" or eval_epsilon
        ],
        "remedy": lambda: [
            paper_group(env, "td3", settings=settings, role="beyond", remedy=remedy)
            for remedy, settings in REMEDIES.items()
        ],
        "sensitivity": lambda: sensitivity_groups(env),
        "continuous": lambda: [
            PolicyGroup(env, algo, method, role="continuous") for algo, method in CONTINUOUS_GROUPS
        ],
        "controls": lambda: controls(env),
        "symmetric-tuning": lambda: symmetric_tuning(env, dqn_settings),
    }
    return [group for family in families for group in build[family]()]
