"""Hyperparameters of representation learning; defaults are the paper's Table 1.

The dataclass is the one source of these numbers: the CLI's ``--set key=value`` overrides any
field, and the whole config is written into every checkpoint. This module imports no torch:
the CLI imports it at start-up, and ``sarl --help`` stays fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sarl_cli.errors import UsageError
from sarl_cli.precision import PRECISIONS, check_precision
from sarl_cli.settings import Settings
from sarl_cli.settings import setting as _help
from sarl_cli.validation import integer, non_negative

#: The methods that learn from the dataset: the paper's method and its four comparisons.
LEARNED_METHODS = ("sarl", "mdp-h", "d-mdp", "jsae", "jsae-c")
#: Reference representations that need no training, to calibrate every policy result: the
#: env's ground-truth state (``oracle``) and a frozen random encoder (``random``).
REFERENCE_METHODS = ("oracle", "random")
#: Early stopping's default patience per method, in epochs (0: all epochs, the paper's fixed
#: schedule). The held-out loss of d-mdp, jsae and jsae-c sits on a plateau for about 25
#: epochs before it falls (maze6, 5k transitions: d-mdp at 0.16-0.18 for epochs 6-30, then
#: to 0.039 by 100), so no rule that watches the loss short of the paper's schedule keeps them
#: out of it; sarl's and mdp-h's fall steadily and then creep.
PATIENCE = {"sarl": 5, "mdp-h": 5, "d-mdp": 0, "jsae": 0, "jsae-c": 0, "oracle": 0, "random": 0}
#: Early stopping's default relative margin: an epoch improves when its held-out total loss is
#: more than this fraction below the last improvement's (any method's loss scale alike).
MIN_REL_DELTA = 0.15

#: The registered methods' names (``sarl_cli.methods`` registers a class for each, and refuses
#: one not named here), kept torch-free so the CLI can refuse an unknown one at once.
METHOD_NAMES = LEARNED_METHODS + REFERENCE_METHODS
#: φ_e's architectures (:data:`sarl_cli.methods.nets.ENCODERS` builds them).
ENCODER_NAMES = ("paper", "strided")
#: Settings of how a representation computes, not what: like ``--device``, never a reason to
#: redo a finished one (a bf16 representation is as good as an fp32 one; each machine picks).
EXECUTION_SETTINGS = ("precision",)


@dataclass(frozen=True)
class ReprConfig(Settings):
    """Everything that determines a representation run, apart from the dataset."""

    method: str = _help(f"representation method: {', '.join(METHOD_NAMES)}", "sarl")
    encoder: str = _help(
        "φ_e's architecture: 'paper' (§4.3: two stride-1 convolutions, FC 64, 32, latent) or "
        "'strided' (for frames of 84x84 and up: four 3x3 convolutions of 32 filters, the "
        "first at stride 2, FC 64 with LayerNorm, 32, latent; SAC-AE's and CURL's shape)",
        "paper",
    )
    latent_dim: int = _help("dimension of the latent state s̄ (Table 1)", 10)
    action_dim: int = _help("dimension of the latent action ā (Table 1)", 5)
    lr: float = _help("Adam learning rate (Table 1)", 5e-4)
    batch_size: int = _help("transitions per minibatch (Table 1)", 256)
    epochs: int = _help("passes over the training split (Table 1)", 100)
    patience: int = _help(
        "stop once the held-out total loss has not improved for this many epochs, keeping the "
        "best epoch's weights; 0 runs all epochs (the paper). Default: the method's own, 5 for "
        "sarl and mdp-h, 0 for d-mdp, jsae and jsae-c (their held-out loss plateaus for "
        "about 25 epochs before it falls)",
        None,  # type: ignore[assignment]  # resolved to the method's own in __post_init__
    )
    min_rel_delta: float = _help(
        "early stopping counts an epoch as an improvement only when its held-out total loss is "
        "more than this fraction below the last improvement's (0: any decrease)",
        MIN_REL_DELTA,
    )
    min_delta: float = _help(
        "an improvement must also beat the last one by more than this absolute amount "
        "(Keras' and Lightning's min_delta; 0: the relative margin alone decides)",
        0.0,
    )
    seed: int = _help("seed of initialisation, split, shuffling and negatives", 0)
    hinge: float = _help("ε of the contrastive hinge loss L_c", 1.0)
    squared: bool = _help("squared instead of Euclidean distances in L_T and L_c", False)
    w_transition: float = _help("weight ω_T of the transition loss", 1.0)
    w_reward: float = _help("weight ω_R of the reward loss", 1.0)
    w_contrastive: float = _help("weight ω_c of the contrastive loss", 1.0)
    w_action: float = _help("weight ω_δ of the action-decoder loss", 1.0)
    w_reconstruction: float = _help("weight of JSAE's next-frame reconstruction loss", 1.0)
    eval_fraction: float = _help("share of episodes held out for evaluation", 0.1)
    dedup_frames: bool = _help("encode each distinct frame of a batch once (exact)", True)
    precision: str = _help(
        f"floating point of the training steps: {', '.join(PRECISIONS)}. auto is bf16 "
        "autocast where the device computes bf16 natively (CUDA with bf16; a CPU with "
        "AVX512-BF16 or AMX), else fp32; bf16 elsewhere is emulated, many times slower "
        "(held-out losses are always fp32)",
        "auto",
    )

    def __post_init__(self) -> None:
        if self.patience is None:  # the method's own (an unknown method is refused later)
            object.__setattr__(self, "patience", PATIENCE.get(self.method, 0))

    def what_it_computes(self) -> dict[str, Any]:
        """The config as a dict without :data:`EXECUTION_SETTINGS`: what makes two
        representations the same."""
        return {k: v for k, v in self.to_dict().items() if k not in EXECUTION_SETTINGS}

    @classmethod
    def from_checkpoint(cls, recorded: dict[str, Any]) -> ReprConfig:
        """The config a checkpoint recorded, in today's fields: a setting added since counts
        at its value before it existed (``min_delta`` and ``min_rel_delta`` at 0: any decrease
        counted), and the retired ``bf16`` flag (before ``precision``) becomes ``precision``
        bf16 or fp32. A setting that no longer exists is a TypeError."""
        recorded = dict(recorded)
        recorded.setdefault("min_delta", 0.0)  # before it existed any decrease counted
        recorded.setdefault("min_rel_delta", 0.0)
        if "bf16" in recorded:
            bf16 = recorded.pop("bf16")
            recorded.setdefault("precision", "bf16" if bf16 else "fp32")
        return cls(**recorded)

    def validate(self) -> ReprConfig:
        if self.method not in METHOD_NAMES:
            known = ", ".join(METHOD_NAMES)
            raise UsageError(f"unknown method {self.method!r}; known: {known}")
        self.check_finite()
        for name in ("latent_dim", "action_dim", "batch_size"):
            integer(name, getattr(self, name), minimum=1)
        integer("epochs", self.epochs, minimum=0 if self.method in REFERENCE_METHODS else 1)
        integer("seed", self.seed, minimum=0)
        integer("patience", self.patience, minimum=0)
        check_precision(self.precision)
        if self.encoder not in ENCODER_NAMES:
            known = ", ".join(ENCODER_NAMES)
            raise UsageError(f"unknown encoder {self.encoder!r}; known: {known}")
        non_negative("min_delta", self.min_delta)
        non_negative("min_rel_delta", self.min_rel_delta)
        if self.min_rel_delta >= 1:
            raise UsageError(f"min_rel_delta must be below 1, got {self.min_rel_delta}")
        weights = ("w_transition", "w_reward", "w_contrastive", "w_action", "w_reconstruction")
        for name in ("hinge", *weights):
            non_negative(name, getattr(self, name))
        if not self.lr > 0:
            raise UsageError(f"lr must be positive, got {self.lr}")
        if not 0 < self.eval_fraction < 1:
            raise UsageError(f"eval_fraction must lie in (0, 1), got {self.eval_fraction}")
        return self
