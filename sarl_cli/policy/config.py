"""Hyperparameters of latent policy learning; defaults from the paper's Table 2 and TD3.

The dataclass is the one source of these numbers; it is written into every policy checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

from sarl_cli.errors import UsageError
from sarl_cli.policy.registry import ALGORITHMS, algorithm, is_sb3
from sarl_cli.policy.sb3_settings import RUN_SETTINGS, split_settings
from sarl_cli.precision import PRECISIONS, check_precision
from sarl_cli.settings import Settings
from sarl_cli.settings import setting as _help
from sarl_cli.validation import integer, non_negative

#: TD3's ways from a latent action to an env action (``latent_action_decoding``).
LATENT_ACTION_DECODINGS = ("decoder", "nearest-code")
#: What an SB3 algorithm acts in (``sb3_actions``).
SB3_ACTIONS = ("latent", "env")
#: Sources of the latent plan's abstract MDP (see :mod:`sarl_cli.policy.agents.plan`).
PLAN_MODELS = ("observed", "learned")
#: What the latent plan makes of a (prototype, action) the dataset never took
#: (``plan_untried``; see :mod:`sarl_cli.policy.agents.plan`).
PLAN_UNTRIED = ("model", "excluded")


@dataclass(frozen=True)
class PolicyConfig(Settings):
    """Everything that determines one seed's policy run, apart from env and representation."""

    algo: str = _help(
        "; ".join(entry.help() for entry in ALGORITHMS.values())
        + "; sb3:NAME (the sb3 extra): the stable-baselines3 algorithm class NAME (PPO, SAC, "
        "TD3, A2C, DQN, ...) on latent states and, but for DQN, latent actions",
        "td3",
    )
    steps: int = _help("env steps of training per seed", 20_000)
    seed: int = _help("seed of the env, exploration and initialisation", 0)
    gamma: float = _help("discount factor", 0.99)
    lr: float = _help("Adam learning rate of actor, critics and Q-network (Table 2)", 5e-4)
    batch_size: int = _help("minibatch size of updates (Table 2)", 64)
    buffer_size: int = _help("replay buffer capacity in transitions", 100_000)
    hidden: int = _help("width of the two hidden layers of every network", 256)
    tau: float = _help("Polyak rate of the target networks", 0.005)
    start_steps: int = _help("initial env steps with uniformly random actions", 1_000)
    exploration_noise: float = _help(
        "TD3: Gaussian σ on the actor's actions in [-1, 1] (latent actions; td3-raw: the "
        "env's box rescaled) (Table 2)",
        0.35,
    )
    target_noise: float = _help("TD3: σ of target policy smoothing", 0.2)
    noise_clip: float = _help("TD3: clip of the target smoothing noise", 0.5)
    policy_delay: int = _help("TD3: critic updates per actor update", 2)
    preact_penalty: float = _help(
        "TD3: weight of a penalty on the actor's squared pre-tanh outputs. It keeps the actor "
        "off the corners of [-1, 1]^dim ā, where tanh' ≈ 0 and learning stalls; 0 is the "
        "paper's TD3",
        0.0,
    )
    latent_action_decoding: str = _help(
        "td3: how ā becomes an env action: 'decoder', argmax δ_d(ā) (the paper's; on a box "
        "of continuous actions δ_d(ā) clipped into it), or 'nearest-code' (discrete actions "
        "only), the action a whose code ψ_e(s̄, a) lies nearest ā, which splits the box into "
        "K state-dependent cells that all exist (beyond the paper)",
        "decoder",
    )
    init_temperature: float = _help(
        "SAC: the entropy temperature α it starts from (CURL's and DrQ's 0.1; from 1.0 the "
        "temperature took over 1,500 steps to fall on PointGoal, whose rewards are small); it "
        "then tunes α so the policy's entropy tracks −dim ā (Haarnoja et al. 2018's second "
        "paper)",
        0.1,
    )
    epsilon: float = _help("DQN: ε of ε-greedy exploration (Table 2)", 0.25)
    double_q: bool = _help(
        "DQN: the Double DQN target (van Hasselt et al. 2016), Q⁻(s̄', argmax_a' Q(s̄', a')) in "
        "place of max_a' Q⁻(s̄', a'). Beyond the paper: the max over K actions is biased "
        "upward, and on robot8 the paper's DQN drifts past the largest possible value; false "
        "is the paper's DQN",
        False,
    )
    eval_every: int = _help(
        "env steps between greedy evaluations, with one more at the last step where steps is "
        "not a multiple of it (fit-policy sizes it, and eval_episodes, to the env's episodes "
        "unless given: see LONG_EPISODE_STEPS)",
        1_000,
    )
    eval_epsilon: float = _help(
        "probability of a uniformly random action at each evaluation step, drawn from each "
        "episode's own seeded generator; 0 is greedy, the paper's. A greedy policy in a "
        "deterministic env can loop between an action and its exact reverse forever (robot8); "
        "DQN's evaluations in Mnih et al. (2015) use 0.05",
        0.0,
    )
    eval_episodes: int = _help("episodes per greedy evaluation", 10)
    checkpoint_every: int = _help("env steps between resumable checkpoints", 5_000)
    encoder_precision: str = _help(
        f"floating point of the frozen encoder φ_e: {', '.join(PRECISIONS)}. auto is fp32: "
        "benchmarks/frozen_encoder.py measured bf16 no faster at 1 frame per call and 3-5x "
        "slower at 10, even on an AMX CPU; bf16 holds φ_e's weights in bf16 (latents stay "
        "fp32)",
        "auto",
    )
    n_prototypes: int = _help(
        "plan: most prototypes of the abstract MDP (more distinct latents: k-means centres)",
        2_000,
    )
    plan_temperature: float = _help(
        "plan: softmax kernel temperature, in units of the mean squared distance between "
        "neighbouring prototypes (→ 0: nearest neighbour)",
        0.1,
    )
    plan_tolerance: float = _help("plan: value iteration stops when max |ΔV| is below this", 1e-6)
    plan_model: str = _help(
        "plan: where the abstract MDP's transitions and rewards come from: 'learned', T̄ and "
        "R̄ for every prototype and action (PRAE's), or 'observed', the dataset's own "
        "transitions and rewards between prototypes wherever it took that action there, "
        "and T̄ and R̄ only where it did not",
        "observed",
    )
    plan_untried: str = _help(
        "plan: a (prototype, action) pair the dataset never took from a prototype it left by "
        "other actions: 'model', valued by T̄ and R̄ like any pair; or 'excluded', no option of "
        "the plan's, in value iteration and in acting (batch-constrained, as BCQ is: the data "
        "holds no evidence of it). A prototype the dataset never left keeps every action",
        "excluded",
    )
    sb3_actions: str = _help(
        "sb3:NAME: 'latent', latent actions ā decoded by δ_d (every algorithm but DQN), or "
        "'env', the env's own actions (PPO or A2C on the K discrete actions, SAC in the env's "
        "box): the control that tells the latent action space from the algorithm",
        "latent",
    )
    sb3_kwargs: dict[str, Any] = field(
        default_factory=dict,
        metadata={
            "help": "sb3:NAME: the algorithm's keyword arguments (SB3's names and defaults), "
            "given as --set key=value"
        },
    )

    @classmethod
    def from_checkpoint(cls, recorded: dict[str, Any]) -> PolicyConfig:
        """The config a checkpoint or record holds, in today's fields: a setting added since
        counts at its value before it existed (``plan_untried`` at ``model``: T̄ and R̄ valued
        every untried pair), any other at its default. A retired setting is a TypeError."""
        return cls(**{"plan_untried": "model", **recorded})

    def evaluates_at(self, step: int) -> bool:
        """Whether training evaluates after ``step`` env steps: every ``eval_every``, and at
        the last step, so that a run's final evaluation is of its final policy."""
        return step % self.eval_every == 0 or step == self.steps

    def validate(self) -> PolicyConfig:
        algorithm(self.algo)  # one line for an unknown algo, or sb3:NAME without the extra
        if self.sb3_kwargs and not is_sb3(self.algo):
            raise UsageError(f"sb3_kwargs are for --algo sb3:NAME, not {self.algo}")
        if self.sb3_actions not in SB3_ACTIONS:
            known = ", ".join(SB3_ACTIONS)
            raise UsageError(f"unknown sb3_actions {self.sb3_actions!r}; known: {known}")
        self.check_finite()
        integer("seed", self.seed, minimum=0)
        integer("start_steps", self.start_steps, minimum=0)
        for name in ("exploration_noise", "target_noise", "noise_clip"):
            non_negative(name, getattr(self, name))
        positive = (
            "steps",
            "batch_size",
            "buffer_size",
            "hidden",
            "policy_delay",
            "eval_every",
            "eval_episodes",
            "checkpoint_every",
        )
        for name in positive:
            integer(name, getattr(self, name), minimum=1)
        if not self.lr > 0 or not 0 < self.gamma <= 1 or not 0 < self.tau <= 1:
            raise UsageError("lr must be positive, gamma and tau in (0, 1]")
        integer("n_prototypes", self.n_prototypes, minimum=1)
        if not self.plan_temperature > 0 or not self.plan_tolerance > 0:
            raise UsageError("plan_temperature and plan_tolerance must be positive")
        if self.plan_model not in PLAN_MODELS:
            known = ", ".join(PLAN_MODELS)
            raise UsageError(f"unknown plan_model {self.plan_model!r}; known: {known}")
        if self.plan_untried not in PLAN_UNTRIED:
            known = ", ".join(PLAN_UNTRIED)
            raise UsageError(f"unknown plan_untried {self.plan_untried!r}; known: {known}")
        if not self.init_temperature > 0:
            raise UsageError(f"init_temperature must be positive, got {self.init_temperature}")
        if self.preact_penalty < 0:
            raise UsageError(f"preact_penalty must be >= 0, got {self.preact_penalty}")
        if self.latent_action_decoding not in LATENT_ACTION_DECODINGS:
            known = ", ".join(LATENT_ACTION_DECODINGS)
            raise UsageError(
                f"unknown latent_action_decoding {self.latent_action_decoding!r}; known: {known}"
            )
        check_precision(self.encoder_precision, "encoder_precision")
        for name in ("epsilon", "eval_epsilon"):
            if not 0 <= getattr(self, name) <= 1:
                raise UsageError(f"{name} must lie in [0, 1], got {getattr(self, name)}")
        return self


def with_settings(config: PolicyConfig, changes: dict[str, Any]) -> PolicyConfig:
    """``--set key=value`` for ``config.algo``: sarl's settings, or for ``sb3:NAME`` its run
    settings and the SB3 algorithm's own keyword arguments (one line for a key of neither)."""
    if not is_sb3(config.algo):
        return config.replace(**changes)
    run, kwargs = split_settings(config.algo, changes)
    return config.replace(**run, sb3_kwargs={**config.sb3_kwargs, **kwargs})


def settings_owned_by(prefix: str) -> tuple[str, ...]:
    """The settings only one kind of algorithm reads, named by their help's ``prefix``
    (``plan:`` the plan's, ``sb3:NAME:`` the SB3 algorithms')."""
    return tuple(f.name for f in fields(PolicyConfig) if f.metadata["help"].startswith(prefix))


def what_it_reads(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` without those its algorithm never reads: an SB3 run reads only its
    :data:`~sarl_cli.policy.sb3_settings.RUN_SETTINGS` and the SB3 settings; the plan reads no
    SB3 setting; a learner reads neither the SB3 settings nor the plan's. So a setting added or
    changed for one kind of algorithm leaves every other kind's runs as they were."""
    algo = settings["algo"]
    if is_sb3(algo):
        read = {"algo", *RUN_SETTINGS, *settings_owned_by("sb3:NAME:")}
        return {k: v for k, v in settings.items() if k in read}
    unread = settings_owned_by("sb3:NAME:")
    if algo != "plan":
        unread += settings_owned_by("plan:")
    return {k: v for k, v in settings.items() if k not in unread}


def changed_settings(recorded: dict[str, Any] | None, config: PolicyConfig) -> list[str] | None:
    """The settings of ``config`` that its algorithm reads and that differ from a checkpoint's
    ``recorded`` ones, as today's config reads them (None where they name a setting that no
    longer exists)."""
    settings = None if recorded is None else recorded_settings(recorded)
    if settings is None:
        return None
    return sorted(k for k, v in what_it_reads(config.to_dict()).items() if settings.get(k) != v)


def extends(recorded: dict[str, Any], config: PolicyConfig) -> bool:
    """Whether ``config`` asks a run of the ``recorded`` settings to train on: every setting
    the same but ``steps``, which is larger (``fit-policy --resume --steps N``)."""
    return changed_settings(recorded, config) == ["steps"] and config.steps > recorded["steps"]


def recorded_settings(recorded: dict[str, Any]) -> dict[str, Any] | None:
    """A checkpoint's settings as today's config reads them: a setting added since it was
    written counts at its default; None where it names a setting that no longer exists."""
    try:
        return PolicyConfig.from_checkpoint(recorded).to_dict()
    except TypeError:
        return None


#: Episodes at least this many env steps long (DMC's 1,000) are evaluated as the pixel-control
#: literature evaluates them (CURL, DrQ): a few episodes every 10k env steps, where the
#: defaults' 10 episodes every 1,000 steps would spend ten times the training's env steps.
LONG_EPISODE_STEPS = 500
LONG_EPISODE_EVALUATION = {"eval_every": 10_000, "eval_episodes": 5}


def evaluation_for(episode_steps: int | None, steps: int) -> dict[str, int]:
    """The evaluation settings an env's episode length calls for: {} (PolicyConfig's own)
    below :data:`LONG_EPISODE_STEPS`, else :data:`LONG_EPISODE_EVALUATION`, evaluating once at
    the end of a run shorter than its period."""
    if episode_steps is None or episode_steps < LONG_EPISODE_STEPS:
        return {}
    every = LONG_EPISODE_EVALUATION["eval_every"]
    return {**LONG_EPISODE_EVALUATION, "eval_every": every if steps >= every else steps}
