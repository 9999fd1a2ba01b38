"""An interrupted fit's state, kept beside its checkpoint, so ``sarl fit-repr --resume`` goes on.

After an epoch (not the last), at most every :data:`KEEP_EVERY_SECONDS`, a fit writes
``<out>.partial`` atomically (a Ctrl-C or a kill mid-write leaves the previous one whole): a
:class:`~sarl_cli.repr.train.FitProgress` and the :class:`FitIdentity` it belongs to. A fit
resumed from it takes the steps the fit never stopped would have taken, so on the same machine
at the same torch thread count it ends with the same bits; the finished checkpoint lists each
run that trained it (its ``segments``: epochs, seconds, hardware, precision, torch threads), and
replaces the partial file. A partial
fit is refused for a fit of other settings or data. Its precision may differ, as a finished
checkpoint's may (:data:`~sarl_cli.repr_config.EXECUTION_SETTINGS`): the weights and Adam's
moments are fp32 either way, and each segment records the precision its steps ran in.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from sarl_cli.atomic import ArtifactKind, write_bytes_atomic
from sarl_cli.checkpoint import load_marked
from sarl_cli.errors import OutputExistsError, UsageError
from sarl_cli.repr.train import FitProgress

#: The schema marker of a partial fit file, and its version.
MARKER, VERSION = "sarl-partial-fit", 1
#: The least seconds between two partial fits written: each holds the weights and Adam's two
#: moments (three times the model; about 0.2-0.7 s to write on a 2-core EPYC even for a 3x3
#: maze's encoder), against maze epochs of seconds. A robot8 epoch (minutes) is kept every time.
KEEP_EVERY_SECONDS = 60.0


def partial_path(out: Path) -> Path:
    """``runs/repr/maze6-sarl-s0.pt`` -> ``runs/repr/maze6-sarl-s0.pt.partial``."""
    return Path(out).with_name(Path(out).name + ".partial")


@dataclass(frozen=True)
class FitIdentity:
    """What a fit computes: its settings without how they are computed
    (:meth:`~sarl_cli.repr_config.ReprConfig.what_it_computes`), and its dataset's
    fingerprint."""

    settings: dict[str, Any]
    dataset: str

    def difference(self, other: FitIdentity) -> str | None:
        """The first thing ``other`` (this run's) does differently, as ``lr 0.001 there,
        0.0005 here``; None when they are the same fit."""
        there = {**self.settings, "dataset": self.dataset}
        here = {**other.settings, "dataset": other.dataset}
        for key in sorted(there.keys() | here.keys()):
            if there.get(key) != here.get(key):
                return f"{key} {there.get(key)} there, {here.get(key)} here"
        return None


@dataclass
class PartialFit:
    """A fit stopped between two epochs, and the runs that trained it so far."""

    identity: FitIdentity
    progress: FitProgress
    #: One entry per run that trained it: ``first_epoch``, ``last_epoch`` (1-based),
    #: ``train_seconds``, ``hardware`` and ``precision`` (what its steps ran in).
    segments: list[dict[str, Any]] = field(default_factory=list)

    @property
    def epochs_done(self) -> int:
        return self.progress.epochs_done


def _read(path: Path) -> dict[str, Any] | None:
    """The payload of a partial fit file of this version, None for anything else (or
    nothing there)."""
    payload = load_marked(path, MARKER)
    return payload if payload and payload["metadata"].get("format_version") == VERSION else None


PARTIAL = ArtifactKind("a sarl partial fit", False, lambda path: _read(path) is not None)


def save_partial(path: Path, partial: PartialFit) -> None:
    """Write ``partial`` to ``path`` atomically, over the previous epoch's."""
    progress = partial.progress
    payload = {
        "metadata": {
            "format": MARKER,
            "format_version": VERSION,
            "identity": asdict(partial.identity),
            "epochs_done": progress.epochs_done,
            "segments": partial.segments,
        },
        "progress": {
            "model": {k: v.detach().cpu() for k, v in progress.model.items()},
            "optimizer": progress.optimizer,
            "stopping": progress.stopping,
            "history": progress.history,
            "rng": progress.rng,
        },
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    write_bytes_atomic(path, buffer.getvalue(), True, PARTIAL)


def epochs_done(path: Path, identity: FitIdentity) -> int:
    """How many epochs the partial fit at ``path`` holds of the fit ``identity`` (0: none,
    or one of another fit): what is left of a fit, for the reproduction's estimates."""
    payload = _read(path)
    if payload is None:
        return 0
    meta = payload["metadata"]
    return meta["epochs_done"] if FitIdentity(**meta["identity"]) == identity else 0


def load_partial(path: Path, device: torch.device) -> PartialFit | None:
    """The partial fit at ``path`` with its tensors on ``device``; None where there is none
    or the file is not one."""
    payload = _read(path)
    if payload is None:
        return None
    meta, saved = payload["metadata"], payload["progress"]
    progress = FitProgress(
        meta["epochs_done"],
        {k: v.to(device) for k, v in saved["model"].items()},
        saved["optimizer"],  # Adam's load_state_dict moves its moments to the weights' device
        saved["stopping"],
        list(saved["history"]),
        saved["rng"],
    )
    return PartialFit(FitIdentity(**meta["identity"]), progress, list(meta["segments"]))


def start_from(
    path: Path,
    identity: FitIdentity,
    device: torch.device,
    resume: bool,
    force: bool,
    note: Callable[[str], None],
) -> PartialFit | None:
    """Where a fit starts: from the partial fit at ``path`` (``resume``, and it is a fit of
    ``identity``), else at epoch 1. A partial fit is never replaced without ``force``: with
    one there, a fit without ``resume`` or one of other settings is refused; with ``force``
    it starts over (a stale partial fit is removed at once, so it can never be resumed)."""
    if not path.exists():
        if resume:
            note(f"nothing to resume at {path}: starting at epoch 1")
        return None
    partial = load_partial(path, device)
    if partial is None:
        raise UsageError(f"{path} is in the way: it is not a partial fit sarl wrote; move it")
    if resume:
        why = partial.identity.difference(identity)
        if why is None:
            done = partial.epochs_done
            note(f"resuming {path}: {done} epoch{'s' if done > 1 else ''} done")
            return partial
        if not force:
            raise UsageError(
                f"{path} is an interrupted fit of something else ({why}); "
                "--force starts this one over"
            )
        note(f"starting over: {path} is an interrupted fit of something else ({why})")
    elif not force:
        raise OutputExistsError(
            f"{path} holds an interrupted fit: --resume continues it, --force starts over"
        )
    discard_partial(path)
    return None


def discard_partial(path: Path) -> None:
    """Remove the partial fit at ``path`` (once its fit is finished or started over)."""
    Path(path).unlink(missing_ok=True)
