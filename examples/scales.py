"""What the reproduction runs: the envs, the policy groups, each scale's sizes and its stated
deviations from the paper. ``reproduce.py`` runs a scale; ``results_report.py`` reads it.

Sizes and deviations are measured, and each carries its measurement beside it, so a reader
can tell why a number is what it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sarl_cli.policy.registry import ALGORITHMS, DISCRETE
from sarl_cli.repr.config import LEARNED_METHODS

#: PolicyConfig fields and their typed values, as a run group or a scale sets them.
Settings = tuple[tuple[str, str | float | int | bool], ...]
REPR_ENVS = ("maze6", "maze14", "robot8")  # all five methods, several seeds (Fig. 5, 9, 11)
POLICY_ENVS = ("maze6", "maze14", "maze5-distractors", "robot3", "robot8")
ROBOT_ENVS = ("robot3", "robot8")
#: Beyond the paper (issue #26): continuous actions, the paper's footnote. On the robot with
#: (v, ω) in a box: latent TD3 on sarl (ψ_e, δ_d regress the action), TD3 in the env's own
#: box on mdp-h's latent states (no action representation), and TD3 on the oracle's true
#: state (on a box the oracle's latent action is the box rescaled, so this is TD3 on raw
#: actions too): the calibration, as oracle DQN is for discrete actions.
CONTINUOUS_ENV = "robot-continuous"
CONTINUOUS_GROUPS = (("td3", "sarl"), ("td3-raw", "mdp-h"), ("td3", "oracle"))
DISTRACTORS = (0, 1, 2, 3)
#: What runs with unseen distractors: the paper's claim is about the latent TD3 (DQN runs
#: without them, beside it); the plan, which costs no env step, is reported beyond the paper.
UNSEEN_DISTRACTOR_ALGOS = ("td3", "plan")
#: Each algorithm's representation: the paper's pairing (td3: sarl, dqn: mdp-h), and the
#: latent plan (beyond the paper) on sarl's learned MDP; the paper's envs have discrete
#: actions, so algorithms for boxes only (td3-raw) are not among them.
POLICY_METHOD = {
    name: entry.default_method for name, entry in ALGORITHMS.items() if DISCRETE in entry.actions
}
FIGURE_METHODS = LEARNED_METHODS
#: The calibration runs: DQN on each reference representation, on every env.
REFERENCE_ALGO = "dqn"
#: Beyond the paper: TD3 with each remedy for latent-action coverage, on these envs.
REMEDIES: dict[str, Settings] = {"nearest-code": (("latent_action_decoding", "nearest-code"),)}
REMEDY_ENVS = ("maze14", "robot8")


@dataclass(frozen=True)
class Deviation:
    """Settings in place of the paper's for every policy group of ``algos`` on an env (every
    algorithm where None), with what they change and why: the report's header names it."""

    description: str
    settings: Settings
    algos: tuple[str, ...] | None = None
    #: What a reader must weigh in a verdict it touches; stated beside each claim on its env.
    caveat: str | None = None

    def applies_to(self, algo: str) -> bool:
        return self.algos is None or algo in self.algos


#: robot8's DQN setting at the robot scale (issue #24), a stated deviation from Table 2: at
#: Table 2's 5e-4 oracle DQN on robot8's true state climbs past the largest possible value
#: (mean Q 0.95, largest seed 1.33, where no value exceeds r_reached = 1), greedy policies loop
#: between an action and its exact reverse, and success falls from 0.68 to 0.24 over 30k steps
#: (examples/value_drift.py, examples/greedy_actions.py); at 1e-4 mean Q stays at 0.71 and
#: success rises to 0.78 at 30k. Compared with a DQN that drifts on the true state, TD3 would
#: be measured against the drift, not against the action representation.
ROBOT8_DQN = Deviation(
    "a learning rate of 1e-4 in place of Table 2's 5e-4, because at 5e-4 oracle DQN's values "
    "climb past the largest possible one and its success falls after its peak",
    (("lr", 1e-4),),
    algos=("dqn",),
)
#: robot8's evaluation protocol at the robot scale (issue #24): greedy evaluations of oracle
#: DQN at 1e-4 level off at 0.78 from 32k steps while its own ε = 0.25 training episodes
#: succeed 0.99 of the time over its last 10k steps, and 22 of 23 failed greedy episodes
#: alternate an action and its exact reverse until the time limit (two poses one reversible
#: step apart whose argmaxes point at each other). Mnih et al. (2015) evaluate DQN at ε = 0.05
#: for this reason; every algorithm on robot8 gets the same protocol. The claims' statistic,
#: success over training episodes (the paper's Fig. 10), reads no evaluation, so this moves
#: only the calibration gate and the final-success columns. It was chosen after the greedy
#: gate failed, after the oracle's final checkpoints read 0.89 at ε = 0.05
#: (examples/greedy_actions.py --epsilon 0.05) and after claim 5's statistic was measured, so
#: the report says so beside the verdict it lets through.
ROBOT8_EVAL = Deviation(
    "ε-greedy evaluations at ε = 0.05 (Mnih et al. 2015) in place of greedy ones, because "
    "greedy policies on robot8 loop between an action and its exact reverse (oracle DQN's "
    "greedy success 0.78 at 40k steps, its own ε = 0.25 training episodes 0.99 over its last "
    "10k); chosen after the greedy calibration failed and claim 5's statistic was measured, "
    "which that statistic (success over training episodes) does not depend on",
    (("eval_epsilon", 0.05),),
    caveat="this verdict passes its calibration only under the ε-greedy evaluation the header "
    "names, chosen after the greedy calibration failed (0.78) and after this statistic was "
    "measured; the statistic reads training episodes, not evaluations, so the protocol "
    "decides only whether the claim gets a verdict",
)
#: Beyond the paper (issue #24): the oracle calibration again with DQN's settings changed from
#: the scale's, each with what it changes, on the envs a scale names: where a scale deviates
#: from Table 2 (robot8), the deviation's evidence is in the report beside it.
CALIBRATION_VARIANTS: dict[str, tuple[str, Settings]] = {
    "table2-lr": ("Table 2's learning rate of 5e-4", (("lr", 5e-4),)),
    "double-q": (
        "the Double DQN target (beyond the paper) at Table 2's learning rate",
        (("lr", 5e-4), ("double_q", True)),
    ),
}
#: Claim 2's sensitivity (issue #24): the paper's maze14 comparison again with one TD3 or DQN
#: setting changed at a time; the paper's groups (σ 0.35, 1000 start steps, ε 0.25) are the
#: baseline each is read against. λ = 0.1 puts the pre-tanh penalty of a saturated actor
#: (pre-tanh ≈ 3) at the scale of its Q-gradient.
SENSITIVITY_ENV = "maze14"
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

    ``role`` is ``paper`` (the paper's pairings, and the latent plan beside them),
    ``reference`` (calibration on the oracle and random representations), ``curve`` (the
    oracle again, for ``steps`` beyond the budget: how many steps would decide), ``beyond``
    (a remedy beyond the paper, with its extra ``settings``), ``sensitivity`` (a paper group
    with one setting changed, :data:`SENSITIVITY`; ``remedy`` tags it and the remedies) or
    ``continuous`` (:data:`CONTINUOUS_GROUPS`).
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


@dataclass(frozen=True)
class Scale:
    """How big each experiment is; everything else is the paper's defaults."""

    samples: dict[str, int]  # dataset transitions per env
    epochs: dict[str, int]  # representation epochs per env
    repr_seeds: dict[str, int]  # per env; used for the 5-method comparison envs
    policy_seeds: int
    policy_steps: dict[str, int]  # env steps per policy seed, per env
    evals_per_run: int  # greedy evaluations over a policy run
    eval_episodes: int
    expected: str  # measured or estimated wall time, for --help and the report
    #: Envs whose oracle DQN also runs this many steps per seed, beyond the budget: the measured
    #: curve that says how many steps would decide a claim the budget leaves undecided.
    oracle_curve_steps: dict[str, int] = field(default_factory=dict)
    #: The envs this scale runs (a part of the paper's), and those of them that get the
    #: five-method comparison; the others fit only what their policies need.
    envs: tuple[str, ...] = POLICY_ENVS
    repr_envs: tuple[str, ...] = REPR_ENVS
    #: Whether it runs claim 2's sensitivity groups (:data:`SENSITIVITY`).
    sensitivity: bool = False
    #: Envs whose oracle calibration also runs with each of :data:`CALIBRATION_VARIANTS`:
    #: where the scale's DQN deviates from Table 2 on an env (``deviations``), they measure
    #: the oracle at Table 2's settings beside it, the deviation's evidence.
    calibration_variant_envs: tuple[str, ...] = ()
    #: Per env, settings in place of the paper's for the groups each names (the references'
    #: included; a calibration variant's own settings win over them).
    deviations: dict[str, tuple[Deviation, ...]] = field(default_factory=dict)

    def __post_init__(self):
        # a variant differs from the scale's oracle calibration only where the scale deviates
        dqn = {env for env in self.deviations if self.dqn_deviation(env)}
        if missing := set(self.calibration_variant_envs) - dqn:
            raise ValueError(f"calibration variants on {sorted(missing)} need a DQN deviation")

    def dqn_deviation(self, env: str) -> Deviation | None:
        """The deviation of ``env``'s DQN training (``algos`` naming DQN), if any."""
        found = [d for d in self.deviations.get(env, ()) if d.algos and REFERENCE_ALGO in d.algos]
        return found[0] if found else None

    def deviation_settings(self, env: str, algo: str) -> Settings:
        """Every deviation's settings for ``algo`` on ``env``, in order."""
        return tuple(
            item for d in self.deviations.get(env, ()) if d.applies_to(algo) for item in d.settings
        )


def per_env(maze6, maze14, maze5_distractors, robot3, robot8) -> dict[str, int]:
    """One value per env of :data:`POLICY_ENVS`, in that order."""
    return dict(zip(POLICY_ENVS, (maze6, maze14, maze5_distractors, robot3, robot8), strict=True))


def only(envs: tuple[str, ...], values: dict[str, int]) -> dict[str, int]:
    """``values`` of just these envs (a scale that runs part of the paper)."""
    return {env: values[env] for env in envs}


SCALES = {
    "smoke": Scale(  # checks the whole pipeline in minutes; its numbers mean nothing
        samples=per_env(300, 300, 300, 300, 300),
        epochs=per_env(1, 1, 1, 1, 1),
        repr_seeds=per_env(1, 1, 1, 1, 1),
        policy_seeds=3,
        policy_steps=per_env(200, 200, 200, 200, 200),
        evals_per_run=2,
        eval_episodes=1,
        expected="about 5 minutes on 2 CPU cores; checks the pipeline, its numbers mean nothing",
        oracle_curve_steps={"robot3": 400},
    ),
    # Sized to about 45 minutes of 2 CPU cores: maze6 (36 distinct frames, cheap) gets 3 seeds
    # and enough epochs to converge; maze14 and robot8 frames cost far more per step, so they
    # get one seed and few epochs, and their representations are not converged.
    "quick": Scale(
        samples=per_env(2000, 3000, 2000, 2500, 2500),
        epochs=per_env(40, 20, 20, 5, 5),
        repr_seeds=per_env(3, 1, 1, 1, 1),
        policy_seeds=10,
        policy_steps=per_env(3000, 6000, 3000, 3000, 3000),
        evals_per_run=4,
        eval_episodes=5,
        expected="about 45-60 minutes on 2 CPU cores",
    ),
    # Meant to decide the claims in at most 150 minutes of 2 CPU cores (issue #11), sized from
    # measured costs on 2 cores (bf16): a maze14 sarl run of 8000 x 40 epochs takes 413 s, and
    # its action decoder needs that many steps to pass the diagnostics; maze14's five methods
    # take 35-40 min together. A robot policy step costs about 6 ms per worker (its frames
    # never repeat), and a failed robot evaluation episode 200 steps, so evaluating weighs as
    # much as training there. So the budget goes to maze14's representations and to mazes
    # long enough for oracle DQN (maze14: 1.00 by 3k steps); the robot gets what is left,
    # 2000 transitions and 1.5k policy steps, which the report calls undecided, and a 7.5k-step
    # oracle curve on robot3 for the budget that would decide (measured before: 0.53 at 6k,
    # 0.67 at 15k; SB3's DQN 0.80 at 20k).
    # Since the batched seed engine (issue #23) policy runs cost less: on the AMX machine
    # benchmarks/seed_batching.py measured 1.1-1.8x the per-seed loop's env steps/s in
    # training and 1.3-1.7x in evaluation (README, Performance). The representations' share
    # is unchanged, so if the policies took about half of the 106 min of its last full run,
    # the decisive scale now takes an estimated 80-100 min on 2 cores (not re-run since).
    # Claim 2's sensitivity groups (issue #24) add 5 maze14 groups: 885 s in all on
    # 2026-12-17 under load 5-9 (TD3 175-259 s each, DQN 70 s), so about 95-115 min in all.
    "decisive": Scale(
        samples=per_env(2000, 8000, 2000, 2000, 2000),
        epochs=per_env(30, 40, 20, 6, 6),
        repr_seeds=per_env(3, 1, 1, 1, 1),
        policy_seeds=10,
        policy_steps=per_env(3000, 6000, 3000, 1500, 1500),
        evals_per_run=4,
        eval_episodes=3,
        expected="about 150 minutes on 2 CPU cores",
        oracle_curve_steps={"robot3": 7500},
        sensitivity=True,
    ),
    # Claims 4 and 5 (issue #24), beside the decisive scale: the robot alone, sized from these
    # measurements (2 cores, Intel Xeon with AMX, 2026-12-17):
    # - representations: at the decisive scale's 2,000 transitions x 6 epochs (about 42
    #   updates) robot8's sarl decoder stays at chance (0.12); at 10,000 x 20 (700 updates) its
    #   action loss leaves ln 8 after about 70 updates and ends at 0.01: action accuracy 1.00,
    #   probe R² 0.57. mdp-h's probe R² on robot8 is 0.41 at the small budget and 0.40 here,
    #   so more updates do not move it (its kNN probe reaches 0.71: position is encoded, but
    #   not linearly); at 20,000 x 20 it passes (0.69, Hits@1 0.28; 1400 updates), the budget
    #   robot8 needs next; examples/action_identifiability.py shows the 8 actions' motions are
    #   distinct (0.1 m / 0.075 m forward, 0 / ±8.7 / ±22.5 degrees).
    # - policies: oracle DQN on robot3, 10 seeds x 20k steps, greedy success 0.04, 0.30, 0.34,
    #   0.38, 0.38, 0.40, 0.48, 0.58, 0.68, 0.68 at every 2k steps: no fall after a peak
    #   (the decisive scale's 7.5k-step fall from 0.67 to 0.47 was within its 3-episode noise),
    #   still rising at 20k; 30k steps per seed leaves room for 0.8. On robot8 it reads 0.24
    #   and 0.50 at 4k and 8k, ahead of robot3, but at 30k steps it peaks at 0.68 (6k) and falls
    #   to 0.24 while its mean Q climbs past 1.0, the largest possible value; at a learning
    #   rate of 1e-4 mean Q stays at 0.71 and success reaches 0.78 (10 seeds x 30k).
    #   So robot8 gets 20,000 transitions, DQN at 1e-4 (ROBOT8_DQN) and 40k steps per seed:
    #   at 1e-4 its oracle's success was still rising at 30k (0.72, 0.80, 0.78 at 24k-30k).
    #   Measured at these sizes: oracle DQN 0.78 at 40k, level from 32k (0.76, 0.74, 0.78); its
    #   greedy failures loop between an action and its exact reverse, and ε-greedy evaluation
    #   at 0.05 (eval_epsilon) reads 0.89 on the same policies (examples/greedy_actions.py).
    #   So every robot8 group is evaluated at ε = 0.05 (ROBOT8_EVAL); robot3, whose greedy
    #   calibration passes (0.88), keeps the paper's greedy evaluation.
    # - cost, measured with two commands sharing the 2 cores: robot8's td3 group 54 min, its
    #   dqn group on mdp-h 34 min, each oracle group about 15 min, its d-mdp 36 min and jsae
    #   13-45 min at 20,000 transitions; the robot scale in all about 4.5 hours of 2 cores.
    "robot": Scale(
        samples=only(ROBOT_ENVS, per_env(0, 0, 0, 10_000, 20_000)),
        epochs=only(ROBOT_ENVS, per_env(0, 0, 0, 20, 20)),
        repr_seeds=only(ROBOT_ENVS, per_env(0, 0, 0, 1, 1)),
        policy_seeds=10,
        policy_steps=only(ROBOT_ENVS, per_env(0, 0, 0, 30_000, 40_000)),
        evals_per_run=10,
        eval_episodes=5,
        expected="about 4.5 hours on 2 CPU cores (resumable: rerun the same command)",
        envs=ROBOT_ENVS,
        repr_envs=("robot8",),
        calibration_variant_envs=("robot8",),
        deviations={"robot8": (ROBOT8_DQN, ROBOT8_EVAL)},
    ),
    # Claim 2's sensitivity alone (issue #24): maze14 at the decisive scale's sizes, so its
    # artifacts are the decisive scale's maze14 ones, plus the groups of SENSITIVITY.
    "sensitivity": Scale(
        samples=only(("maze14",), per_env(0, 8000, 0, 0, 0)),
        epochs=only(("maze14",), per_env(0, 40, 0, 0, 0)),
        repr_seeds=only(("maze14",), per_env(0, 1, 0, 0, 0)),
        policy_seeds=10,
        policy_steps=only(("maze14",), per_env(0, 6000, 0, 0, 0)),
        evals_per_run=4,
        eval_episodes=3,
        expected="about 40 minutes on 2 CPU cores",
        envs=("maze14",),
        repr_envs=(),
        sensitivity=True,
    ),
    # Beyond the paper (issue #26): continuous actions on the robot, its own scale so the
    # decisive one keeps its 150 minutes; the robot scale's sizes. Measured 2026-12-17: 87 min
    # beside other runs (20 min of representations, 25-26 min per TD3 group on sarl or mdp-h
    # with 2 workers, 16 min on the oracle).
    "continuous": Scale(
        samples={CONTINUOUS_ENV: 10_000},
        epochs={CONTINUOUS_ENV: 20},
        repr_seeds={CONTINUOUS_ENV: 1},
        policy_seeds=10,
        policy_steps={CONTINUOUS_ENV: 30_000},
        evals_per_run=10,
        eval_episodes=5,
        expected="87 minutes on 2 CPU cores (measured beside other runs)",
        envs=(CONTINUOUS_ENV,),
        repr_envs=(),
    ),
    "paper": Scale(
        samples=per_env(20_000, 50_000, 20_000, 20_000, 20_000),
        epochs=per_env(100, 100, 100, 100, 100),
        repr_seeds=per_env(3, 3, 3, 3, 3),
        policy_seeds=10,
        policy_steps=per_env(20_000, 50_000, 20_000, 50_000, 50_000),
        evals_per_run=20,
        eval_episodes=10,
        expected="not measured (no GPU was lent); estimated 2-4 hours on one GPU with 16 CPU "
        "cores, see the README",
    ),
}
