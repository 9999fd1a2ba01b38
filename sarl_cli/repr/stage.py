"""Stage 2 end to end: a dataset in, a trained and evaluated representation checkpoint out."""

from __future__ import annotations

import secrets
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sarl_cli.checkpoint import check_checkpoint_writable, save_checkpoint
from sarl_cli.console import SILENT, StageProgress
from sarl_cli.data import Dataset, load_dataset
from sarl_cli.envs.registry import is_grid_maze, probe_targets, short_name
from sarl_cli.errors import UsageError, WriteError
from sarl_cli.methods import ReprConfig, RepresentationMethod, get_method
from sarl_cli.paths import REPR_DIR
from sarl_cli.precision import Precision, probe_hardware, resolve_precision
from sarl_cli.repr import resume
from sarl_cli.repr.batching import TrainingData
from sarl_cli.repr.compiled import compile_by_default
from sarl_cli.repr.evaluate import evaluate
from sarl_cli.repr.resume import (
    FitIdentity,
    PartialFit,
    discard_partial,
    partial_path,
    save_partial,
    start_from,
)
from sarl_cli.repr.train import FitProgress, TrainResult, build_model, train_representation
from sarl_cli.tensorboard import RunWriter, event_folder, open_writer
from sarl_cli.torch_utils import seed_everything


def default_output(env_id: str, config: ReprConfig) -> Path:
    """``runs/repr/<env>-<method>-s<seed>.pt``."""
    return REPR_DIR / f"{short_name(env_id)}-{config.method}-s{config.seed}.pt"


def grid_cell_labels(env_id: str, states: np.ndarray) -> np.ndarray | None:
    """One integer label per agent cell for grid mazes, None for other envs."""
    if not is_grid_maze(env_id):
        return None
    return np.unique(states[:, :2], axis=0, return_inverse=True)[1].ravel()


#: The prefix of the held-out loss terms in each epoch's record (``held_out_total``).
HELD_OUT = "held_out_"
#: Held-out metrics that need the dataset's ground-truth state.
NEEDS_GROUND_TRUTH = ("probe_r2", "knn_mse", "gtc_mean", "gtc_min", "knn_cell_accuracy")
#: The largest first FC layer of φ_e that fit-repr builds (weights): 64 × 64·(H−6)·(W−6).
MAX_ENCODER_FC_WEIGHTS = 100_000_000


def env_obs(meta: dict[str, Any]) -> dict[str, Any]:
    """The dataset's frames recipe and ground-truth source, which the policy stage rebuilds
    the env from (empty for a sarl env used as it is)."""
    from sarl_cli.data.schema import OBS_DEFAULTS

    return {k: meta[k] for k in OBS_DEFAULTS if meta[k] != OBS_DEFAULTS[k]}


def check_encoder_size(obs_shape: list[int], data_path: Path, encoder: str = "paper") -> None:
    """Refuse frames so large that φ_e's first FC layer would not fit in memory, or too small
    for the strided encoder's convolutions."""
    from sarl_cli.methods.nets import encoder_fc_weights, strided_map

    height, width, _ = obs_shape
    if encoder == "strided" and min(strided_map(height, width)) < 1:
        raise UsageError(
            f"{data_path} holds {height}x{width} frames, too small for the strided encoder "
            "(15x15 at least); use --set encoder=paper"
        )
    weights = encoder_fc_weights(encoder, height, width)
    if weights > MAX_ENCODER_FC_WEIGHTS:
        fix = "--set encoder=strided, or " if encoder == "paper" else ""
        raise UsageError(
            f"{data_path} holds {height}x{width} frames: the {encoder} encoder would need "
            f"{weights / 1e6:.0f}M weights in its first FC layer; use {fix}collect it again "
            "with a smaller --obs-size"
        )


@dataclass
class ReprRun:
    """What ``fit_representation`` produced: the checkpoint and the model still in memory."""

    path: Path
    metadata: dict[str, Any]
    model: RepresentationMethod


def configure_for(
    config: ReprConfig, dataset: Dataset, data_path: Path
) -> tuple[ReprConfig, np.ndarray | None]:
    """The config ``config.method`` runs with on ``dataset`` (the sizes its data fixes, as the
    checkpoint records it), and the dataset's probe features (None without ground truth)."""
    meta = dataset.meta
    known = meta["state_dim"] > 0  # ground truth is optional for third-party envs
    features = probe_targets(meta["env_id"], dataset["state"]) if known else None
    method = get_method(config.method)
    if method.reads_state and features is None:
        raise UsageError(f"{data_path} records no ground-truth state, which the oracle encodes")
    state_dim = 0 if features is None else features.shape[1]
    return method.configure(config, state_dim, dataset.action_space), features


def fit_representation(
    data_path: Path,
    config: ReprConfig,
    device: torch.device,
    out: Path | None,
    force: bool,
    progress: StageProgress = SILENT,
    tensorboard: bool = False,
    compile: bool | None = None,
    note: Callable[[str], None] | None = None,
    resume: bool = False,
) -> ReprRun:
    """Train ``config.method`` on the dataset at ``data_path``, evaluate it, save a checkpoint.

    The output is checked (writable, not the dataset, replaceable with ``force``) before
    training; if saving still fails afterwards, the weights go to a recovery file (see
    :func:`save_or_recover`), so a full disk never costs the training time. ``progress``
    hears of every step and gets one line of mean losses per epoch. With ``tensorboard``,
    every loss term per epoch (train and held out), the final held-out metrics and the
    settings go to TensorBoard events in :func:`~sarl_cli.tensorboard.event_folder` ``(out)``.

    Training runs in ``config.precision`` resolved for ``device`` (:mod:`sarl_cli.precision`),
    and ``compile`` (None: :func:`~sarl_cli.repr.compiled.compile_by_default`) sends its losses
    through torch.compile; the checkpoint records both as they ran. ``note(line)`` (default
    ``progress.log``) hears the warning about emulated bf16 and the compile notes.

    A trained method writes its state between epochs to ``<out>.partial``
    (:mod:`sarl_cli.repr.resume`); with ``resume`` the fit goes on from it, to the checkpoint
    the fit never stopped would have written. A partial fit is replaced only with ``force``.
    """
    config.validate()
    dataset = load_dataset(data_path)
    meta = dataset.meta
    config, features = configure_for(config, dataset, data_path)
    out = out if out is not None else default_output(meta["env_id"], config)
    check_checkpoint_writable(out, "representation", force, inputs=[data_path])
    hparams = {**config.to_dict(), "env_id": meta["env_id"], "data": str(data_path)}
    writer = open_writer(event_folder(out) if tensorboard else None, hparams)
    try:
        options = RunOptions(compile, note or progress.log, resume, force)
        return _fit(
            data_path, dataset, config, features, device, out, force, progress, writer, options
        )
    finally:
        if writer is not None:
            writer.close()


def _fit(
    data_path: Path,
    dataset: Dataset,
    config: ReprConfig,
    features: np.ndarray | None,
    device: torch.device,
    out: Path,
    force: bool,
    progress: StageProgress,
    writer: RunWriter | None,
    options: RunOptions,
) -> ReprRun:
    """:func:`fit_representation` once its inputs and output are checked."""
    meta = dataset.meta
    method = get_method(config.method)
    started = time.perf_counter()

    def on_epoch(epoch: int, means: dict[str, float]) -> None:
        train = {k: v for k, v in means.items() if not k.startswith(HELD_OUT)}
        held_out = {k.removeprefix(HELD_OUT): v for k, v in means.items() if k.startswith(HELD_OUT)}
        shown = "  ".join(f"{name} {value:.4f}" for name, value in train.items())
        total = f"  held-out total {held_out['total']:.4f}" if "total" in held_out else ""
        progress.log(f"epoch {epoch + 1}/{config.epochs}  {shown}{total}")
        if writer is not None:
            writer.scalars(epoch + 1, "train", train)
            writer.scalars(epoch + 1, "held_out", held_out)

    if not method.reads_state:
        check_encoder_size(meta["obs_shape"], data_path, config.encoder)
    segments: list[dict[str, Any]] = []
    if method.trainable:
        result, segments = train_resumably(
            dataset, config, device, out, progress, options, on_epoch
        )
    else:
        result = build_reference(dataset, config, features, device)
        progress.log(f"{config.method}: a reference representation, built without training")
    train_seconds = time.perf_counter() - started
    metrics = evaluate(
        result.model,
        result.data,
        features,
        grid_cell_labels(meta["env_id"], dataset["state"]) if features is not None else None,
        seed=config.seed,
    )
    if writer is not None:
        writer.scalars(result.epochs_run, "metrics", metrics)
    model = result.model
    metadata = {
        "method": config.method,
        "config": config.to_dict(),
        "env_id": meta["env_id"],
        "env_kwargs": meta["env_kwargs"],
        "env_obs": env_obs(meta),
        "skipped_metrics": [] if features is not None else list(NEEDS_GROUND_TRUTH),
        "obs_shape": meta["obs_shape"],
        "n_actions": meta["n_actions"],
        "action_space": model.action_space.to_attr(),
        "latent_dim": config.latent_dim,
        "action_dim": config.action_dim if model.has_action_encoder else None,
        "inputs": {
            "dataset": {"path": str(Path(data_path).resolve()), "fingerprint": meta["fingerprint"]}
        },
        "metrics": metrics,
        "history": result.history,
        "epochs_run": result.epochs_run,
        "best_epoch": result.best_epoch,
        "device": str(device),
        # a resumed fit's runs together (a reference's build has no segments)
        "train_seconds": round(sum(s["train_seconds"] for s in segments) or train_seconds, 1),
        "segments": segments,
        "torch_version": torch.__version__,
        **execution_record(result, config, device, options.compile),
    }
    written = save_or_recover(out, model.state_dict(), metadata, force, Path(data_path))
    discard_partial(partial_path(out))
    return ReprRun(out, written, model)


def train_resumably(
    dataset: Dataset,
    config: ReprConfig,
    device: torch.device,
    out: Path,
    progress: StageProgress,
    options: RunOptions,
    on_epoch: Callable[[int, dict[str, float]], None],
) -> tuple[TrainResult, list[dict[str, Any]]]:
    """Train ``config.method`` from epoch 1, or from the partial fit beside ``out`` (with
    ``options.resume``), keeping the fit there after an epoch at most every
    :data:`~sarl_cli.repr.resume.KEEP_EVERY_SECONDS`; returns the result and
    the runs that trained it (the checkpoint's ``segments``)."""
    started = time.perf_counter()
    precision = resolve_precision(config.precision, device)
    if precision.warning:
        options.note(precision.warning)
    saved = partial_path(out)
    identity = FitIdentity(config.what_it_computes(), dataset.meta["fingerprint"])
    partial = start_from(saved, identity, device, options.resume, options.force, options.note)
    done = partial.epochs_done if partial else 0
    earlier = list(partial.segments) if partial else []
    steps: list[int] = []  # per epoch, once training starts

    def segment(last_epoch: int) -> dict[str, Any]:
        seconds = round(time.perf_counter() - started, 1)
        return {"first_epoch": done + 1, "last_epoch": last_epoch, "train_seconds": seconds,
                "hardware": precision.hardware.describe(), "precision": precision.used,
                "torch_threads": torch.get_num_threads()}  # fmt: skip

    kept_at = [started]

    def keep(state: FitProgress) -> None:
        if time.perf_counter() - kept_at[0] < resume.KEEP_EVERY_SECONDS:
            return
        save_partial(saved, PartialFit(identity, state, [*earlier, segment(state.epochs_done)]))
        kept_at[0] = time.perf_counter()

    def on_start(steps_per_epoch: int) -> None:
        steps.append(steps_per_epoch)
        what = f"fit-repr {config.method}" + (
            "" if get_method(config.method).reads_state else f", {config.encoder} φ_e"
        )
        what += f" (from epoch {done + 1})" if done else ""
        progress.start(what, (config.epochs - done) * steps_per_epoch)

    result = train_representation(
        dataset,
        config,
        device,
        lambda epoch, losses: progress.advance(1),
        on_epoch,
        on_start,
        compile=options.compile_on(device),
        precision=precision,
        on_note=options.note,
        on_horizon=lambda epochs: progress.retotal((epochs - done) * steps[0]),
        resume=partial.progress if partial else None,
        on_progress=keep,
    )
    return result, [*earlier, segment(result.epochs_run)]


@dataclass(frozen=True)
class RunOptions:
    """How a run computes, beside its config: ``compile`` (None: the default for the device),
    where its one-line notes go, and whether it resumes a partial fit."""

    compile: bool | None
    note: Callable[[str], None]
    resume: bool = False
    #: Whether a partial fit of other settings (or one not resumed) may be started over.
    force: bool = False

    def compile_on(self, device: torch.device) -> bool:
        return compile_by_default(probe_hardware(device)) if self.compile is None else self.compile


def execution_record(
    result: TrainResult, config: ReprConfig, device: torch.device, compile: bool | None
) -> dict[str, Any]:
    """The checkpoint's ``precision`` (as used, as asked, and the CPU capability or GPU name)
    and ``compile`` (as asked, whether the run compiled, its compile time or failure). A
    reference method trains nothing: fp32, uncompiled."""
    precision = result.precision or Precision(config.precision, "fp32", probe_hardware(device))
    losses = result.losses
    return {
        "precision": precision.record(),
        "compile": {
            "requested": "auto" if compile is None else compile,
            "used": bool(losses and losses.compiled),
            "compile_seconds": round(losses.compile_seconds, 1) if losses else 0.0,
            "failure": losses.failure if losses else None,
        },
    }


def build_reference(
    dataset: Dataset, config: ReprConfig, features: np.ndarray | None, device: torch.device
) -> TrainResult:
    """An untrained reference representation, calibrated on the training split only."""
    seed_everything(config.seed)
    data = TrainingData.build(dataset, config.eval_fraction, config.seed, device)
    model = build_model(config, dataset.meta["obs_shape"], data.action_space, device)
    if features is not None:
        model.calibrate(torch.as_tensor(features[data.train], device=device))
    return TrainResult(model.eval(), data)


def recovery_folders() -> list[Path]:
    """Where a checkpoint goes when its own path cannot be written: the temp folder, home."""
    return [Path(tempfile.gettempdir()), Path.home()]


def save_or_recover(
    out: Path, state_dict: dict, metadata: dict, force: bool, data_path: Path
) -> dict[str, Any]:
    """Save the checkpoint at ``out``; on a write failure, save it in a recovery folder and
    fail with one line that says where it is."""
    try:
        return save_checkpoint(out, "representation", state_dict, metadata, force, [data_path])
    except WriteError as failure:
        for folder in recovery_folders():
            rescue = folder / f"sarl-recovered-{secrets.token_hex(4)}-{Path(out).name}"
            try:
                save_checkpoint(rescue, "representation", state_dict, metadata, False)
            except WriteError:
                continue
            raise WriteError(
                f"{failure}; the trained representation is safe at {rescue} (move it and its "
                f".json sidecar to {out} once there is room)"
            ) from None
        raise WriteError(f"{failure}; no recovery folder was writable either") from None
