"""Stage 2, ``sarl fit-repr``: the training loop, generic over every registered method.

Minibatches come from :mod:`sarl_cli.repr.batching`; with ``dedup_frames`` a batch carries each
distinct frame once (exact, see :func:`~sarl_cli.repr.batching.make_batch`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.data import Dataset
from sarl_cli.errors import SarlError
from sarl_cli.methods import ReprConfig, RepresentationMethod, get_method
from sarl_cli.precision import Precision, resolve_precision
from sarl_cli.repr.batching import TrainingData, make_batch
from sarl_cli.repr.compiled import LossFunction
from sarl_cli.repr.evaluate import held_out_losses
from sarl_cli.torch_utils import seed_everything


def build_model(
    config: ReprConfig, obs_shape, action_space: ActionSpace | int, device
) -> RepresentationMethod:
    """``config.method``'s networks for frames of ``obs_shape`` and the env's actions (an int
    K: K discrete actions), on ``device``."""
    model = get_method(config.method)(config, tuple(obs_shape), action_space)
    return model.to(device=device, memory_format=torch.channels_last)


@dataclass
class TrainResult:
    """The trained model (the best epoch's weights under early stopping) and its record.

    ``history`` holds each epoch's mean training losses plus every held-out loss term as
    ``held_out_<term>``; ``held_out_total`` is the one early stopping watches. ``best_epoch``
    (1-based) is the epoch whose weights the model has, ``epochs_run`` how many epochs ran.
    """

    model: RepresentationMethod
    data: TrainingData
    history: list[dict[str, float]] = field(default_factory=list)
    epochs_run: int = 0
    best_epoch: int = 0
    precision: Precision | None = None  # what the training steps ran in
    losses: LossFunction | None = None  # compiled or eager, and the compile time


class EarlyStopping:
    """Tracks the held-out total loss, keeps a copy of the best epoch's weights, and says when
    ``patience`` epochs (0: never) have passed without an improvement on the loss of the last
    improvement (the mark) by more than ``min_rel_delta`` of it and more than ``min_delta``.

    The relative margin makes the rule the same on every method's loss scale (as
    ``ReduceLROnPlateau``'s relative threshold). The weights kept are those of the lowest
    loss, whether or not that epoch improved by the margins: they decide only when to stop.
    """

    def __init__(
        self,
        model: RepresentationMethod,
        patience: int,
        min_delta: float = 0.0,
        min_rel_delta: float = 0.0,
    ) -> None:
        self.model, self.patience = model, patience
        self.min_delta, self.min_rel_delta = min_delta, min_rel_delta
        self.best_loss, self.best_epoch, self.best_state = math.inf, 0, None
        self.mark_loss, self.mark_epoch = math.inf, 0  # the last improvement by the margins

    def improves(self, loss: float) -> bool:
        """Whether ``loss`` beats the mark by both margins (any finite loss beats none)."""
        if math.isinf(self.mark_loss):
            return True
        margin = max(self.min_delta, self.min_rel_delta * abs(self.mark_loss))
        return loss < self.mark_loss - margin

    def update(self, epoch: int, loss: float) -> bool:
        """Record epoch ``epoch``'s (0-based) held-out loss; True when training should stop."""
        if loss < self.best_loss:
            self.best_loss, self.best_epoch = loss, epoch + 1
            if self.patience:
                state = self.model.state_dict()
                self.best_state = {k: v.detach().clone() for k, v in state.items()}
        if self.improves(loss):
            self.mark_loss, self.mark_epoch = loss, epoch + 1
        return bool(self.patience) and epoch + 1 - self.mark_epoch >= self.patience

    def horizon(self, limit: int) -> int:
        """The epoch the run ends at if the loss improves no further (``limit`` at most)."""
        return min(limit, self.mark_epoch + self.patience) if self.patience else limit

    def restore(self) -> None:
        """Load the best epoch's weights (with patience 0 the model keeps its last ones)."""
        if self.best_state is not None:
            self.model.load_state_dict(self.best_state)

    def state(self) -> dict[str, Any]:
        """What :meth:`load` needs to go on as if never stopped: the best and the mark."""
        return {
            "best_loss": self.best_loss,
            "best_epoch": self.best_epoch,
            "best_state": self.best_state,
            "mark_loss": self.mark_loss,
            "mark_epoch": self.mark_epoch,
        }

    def load(self, state: dict[str, Any]) -> None:
        self.best_loss, self.best_epoch = state["best_loss"], state["best_epoch"]
        self.best_state = state["best_state"]
        self.mark_loss, self.mark_epoch = state["mark_loss"], state["mark_epoch"]


@dataclass
class FitProgress:
    """A fit between two epochs: all that its next epoch starts from, so a fit continued from
    it takes the same steps as one never stopped (the same weights, Adam moments, batch order,
    negatives and early-stopping marks). Its tensors are the live ones: save it before the
    next step. :mod:`sarl_cli.repr.resume` keeps it on disk."""

    epochs_done: int
    model: dict[str, torch.Tensor]
    optimizer: dict[str, Any]
    stopping: dict[str, Any]
    history: list[dict[str, float]]
    #: The loop's random streams: the batch order's numpy generator, the negatives' torch
    #: generator, and torch's global one (nothing in training draws from it; kept anyway).
    rng: dict[str, Any]


def loop_generators(rng: np.random.Generator, generator: torch.Generator) -> dict[str, Any]:
    return {
        "batch_order": rng.bit_generator.state,
        "negatives": generator.get_state(),
        "torch": torch.get_rng_state(),
    }


def restore_generators(
    state: dict[str, Any], rng: np.random.Generator, generator: torch.Generator
) -> None:
    rng.bit_generator.state = state["batch_order"]
    generator.set_state(state["negatives"])
    torch.set_rng_state(state["torch"])


def early_stop_summary(
    history: list[dict[str, float]], config: ReprConfig, best_epoch: int
) -> str | None:
    """One line on a run that early stopping ended before ``config.epochs``, and whether its
    held-out loss was still falling then, its last epoch its lowest (None for a run that went
    the whole way)."""
    run = len(history)
    if not config.patience or run >= config.epochs:
        return None
    losses = [h["held_out_total"] for h in history]
    window = losses[-config.patience - 1 :]  # the mark and the epochs without improvement
    margin = f"{config.min_rel_delta:.0%}" + (
        f" (and {config.min_delta:g})" if config.min_delta else ""
    )
    line = (
        f"stopped early after epoch {run} of {config.epochs} (weights of epoch {best_epoch}): "
        f"the held-out total loss fell by less than {margin} in {config.patience} epochs"
    )
    fall = (window[0] - window[-1]) / abs(window[0]) if window[0] else 0.0
    if best_epoch == run and fall > 0:  # its last epoch was its lowest: it had not levelled
        line += f", but was still falling ({fall / config.patience:.1%} an epoch)"
    return line + f"; the paper trains all {config.epochs} epochs: --patience 0"


def check_finite(losses: dict[str, torch.Tensor], epoch: int, step: int) -> None:
    bad = [name for name, value in losses.items() if not torch.isfinite(value).all()]
    if bad:
        raise SarlError(
            f"non-finite {bad[0]} loss at epoch {epoch + 1}, step {step + 1}; "
            "try a lower --lr (training stopped, nothing written)"
        )


def backpropagate(
    optimizer: torch.optim.Optimizer, epoch: int, step: int, losses: dict[str, torch.Tensor]
) -> None:
    """The step's gradients: refuse a non-finite loss, then ``total``'s backward pass."""
    check_finite(losses, epoch, step)
    optimizer.zero_grad(set_to_none=True)
    losses["total"].backward()


def train_representation(
    dataset: Dataset,
    config: ReprConfig,
    device: torch.device,
    on_step: Callable[[int, dict[str, float]], None] | None = None,
    on_epoch: Callable[[int, dict[str, float]], None] | None = None,
    on_start: Callable[[int], None] | None = None,
    compile: bool = False,
    precision: Precision | None = None,
    on_note: Callable[[str], None] | None = None,
    on_horizon: Callable[[int], None] | None = None,
    resume: FitProgress | None = None,
    on_progress: Callable[[FitProgress], None] | None = None,
) -> TrainResult:
    """Fit ``config.method`` on ``dataset``; returns the model, data and per-epoch mean losses.

    After every epoch the held-out total loss is measured (fp32, fixed negatives: the same
    :func:`~sarl_cli.repr.evaluate.held_out_losses` the final evaluation reports); with
    ``config.patience`` > 0 training stops once it has not improved by its margins
    (:class:`EarlyStopping`) for that many epochs, and the model gets the best epoch's
    weights back.
    ``on_start(steps_per_epoch)``, ``on_step(epoch, losses)`` and ``on_epoch(epoch,
    mean_losses)`` report progress.

    Training steps run in ``precision`` (default: ``config.precision`` resolved for
    ``device``, see :mod:`sarl_cli.precision`); with ``compile`` the losses of the training
    step and of the held-out evaluation go through torch.compile
    (:class:`~sarl_cli.repr.compiled.LossFunction`). ``on_note(line)`` hears the one-line
    notes: a warning about emulated bf16, the compile time after the first epoch, a failed
    compilation. ``on_horizon(epochs)`` hears, after every epoch, how many epochs the run
    takes if the loss improves no further (what a time-left estimate should aim at).

    ``on_progress(progress)`` hears the :class:`FitProgress` after every epoch but the last,
    and ``resume`` continues a fit from one (``config`` and ``dataset`` must be those it was
    made with: :mod:`sarl_cli.repr.resume` checks), to the same bits as the fit never stopped.
    """
    config.validate()
    note = on_note or (lambda line: None)
    if precision is None:
        precision = resolve_precision(config.precision, device)
        if precision.warning:
            note(precision.warning)
    generator = seed_everything(config.seed)
    data = TrainingData.build(dataset, config.eval_fraction, config.seed, device)
    model = build_model(config, dataset.meta["obs_shape"], data.action_space, device)
    # Fused Adam: the same update in one kernel (on the encoder's 7.9M-weight FC layer, 4 ms
    # instead of 34 ms per step on the 2-core development CPU).
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)
    rng = np.random.default_rng(config.seed)
    steps_per_epoch = math.ceil(len(data.train) / config.batch_size)
    losses_of = LossFunction(model, compile, note)
    result = TrainResult(model, data, precision=precision, losses=losses_of)
    stopping = EarlyStopping(model, config.patience, config.min_delta, config.min_rel_delta)
    first_epoch = 0
    if resume is not None:
        model.load_state_dict(resume.model)
        optimizer.load_state_dict(resume.optimizer)
        stopping.load(resume.stopping)
        restore_generators(resume.rng, rng, generator)
        result.history = list(resume.history)
        first_epoch = result.epochs_run = resume.epochs_done
    if on_start:
        on_start(steps_per_epoch)
    model.train()
    for epoch in range(first_epoch, config.epochs):
        order = rng.permutation(data.train)
        sums: dict[str, float] = {}
        for step in range(steps_per_epoch):
            idx = order[step * config.batch_size : (step + 1) * config.batch_size]
            batch = make_batch(data, idx, generator, config.dedup_frames)
            backward = functools.partial(backpropagate, optimizer, epoch, step)
            losses = losses_of(batch, backward, precision.autocast)
            optimizer.step()
            values = {name: float(value.detach()) for name, value in losses.items()}
            for name, value in values.items():
                sums[name] = sums.get(name, 0.0) + value
            if on_step:
                on_step(epoch, values)
        means = {name: total / steps_per_epoch for name, total in sums.items()}
        model.eval()
        held_out = held_out_losses(model, data, config.seed, losses=losses_of)
        means |= {f"held_out_{k.removeprefix('loss_')}": v for k, v in held_out.items()}
        model.train()
        if epoch == first_epoch and losses_of.compiled:
            note(
                f"torch.compile: {losses_of.compile_seconds:.1f} s to compile the training "
                "step and the held-out evaluation"
            )
        result.history.append(means)
        result.epochs_run = epoch + 1
        stop = stopping.update(epoch, means["held_out_total"])
        if on_horizon:
            on_horizon(stopping.horizon(config.epochs))
        if on_epoch:
            on_epoch(epoch, means)
        if stop:
            break
        if on_progress and epoch + 1 < config.epochs:
            state = FitProgress(
                epoch + 1,
                model.state_dict(),
                optimizer.state_dict(),
                stopping.state(),
                result.history,
                loop_generators(rng, generator),
            )
            on_progress(state)
    stopping.restore()
    result.best_epoch = stopping.best_epoch if config.patience else result.epochs_run
    model.eval()
    return result
