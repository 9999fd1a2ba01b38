"""Stage 2 end to end: a dataset in, a trained and evaluated representation checkpoint out."""

from __future__ import annotations

import secrets
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sarl_cli.checkpoint import check_checkpoint_writable, save_checkpoint
from sarl_cli.console import SILENT, StageProgress
from sarl_cli.data import load_dataset
from sarl_cli.envs.registry import is_grid_maze, probe_targets, short_name
from sarl_cli.errors import WriteError
from sarl_cli.methods import ReprConfig, RepresentationMethod
from sarl_cli.paths import REPR_DIR
from sarl_cli.repr.evaluate import evaluate
from sarl_cli.repr.train import train_representation


def default_output(env_id: str, config: ReprConfig) -> Path:
    """``runs/repr/<env>-<method>-s<seed>.pt``."""
    return REPR_DIR / f"{short_name(env_id)}-{config.method}-s{config.seed}.pt"


def grid_cell_labels(env_id: str, states: np.ndarray) -> np.ndarray | None:
    """One integer label per agent cell for grid mazes, None for other envs."""
    if not is_grid_maze(env_id):
        return None
    return np.unique(states[:, :2], axis=0, return_inverse=True)[1].ravel()


@dataclass
class ReprRun:
    """What ``fit_representation`` produced: the checkpoint and the model still in memory."""

    path: Path
    metadata: dict[str, Any]
    model: RepresentationMethod


def fit_representation(
    data_path: Path,
    config: ReprConfig,
    device: torch.device,
    out: Path | None,
    force: bool,
    progress: StageProgress = SILENT,
) -> ReprRun:
    """Train ``config.method`` on the dataset at ``data_path``, evaluate it, save a checkpoint.

    The output is checked (writable, not the dataset, replaceable with ``force``) before
    training; if saving still fails afterwards, the weights go to a recovery file (see
    :func:`save_or_recover`), so a full disk never costs the training time. ``progress``
    hears of every step and gets one line of mean losses per epoch.
    """
    config.validate()
    dataset = load_dataset(data_path)
    meta = dataset.meta
    out = out if out is not None else default_output(meta["env_id"], config)
    check_checkpoint_writable(out, "representation", force, inputs=[data_path])
    started = time.perf_counter()

    def on_start(steps_per_epoch: int) -> None:
        progress.start(f"fit-repr {config.method}", config.epochs * steps_per_epoch)

    def on_epoch(epoch: int, means: dict[str, float]) -> None:
        shown = "  ".join(f"{name} {value:.4f}" for name, value in means.items())
        elapsed = time.perf_counter() - started
        progress.log(f"epoch {epoch + 1}/{config.epochs}  {shown}  [{elapsed:.0f} s]")

    result = train_representation(
        dataset, config, device, lambda epoch, losses: progress.advance(1), on_epoch, on_start
    )
    train_seconds = time.perf_counter() - started
    metrics = evaluate(
        result.model,
        result.data,
        probe_targets(meta["env_id"], dataset["state"]),
        grid_cell_labels(meta["env_id"], dataset["state"]),
        seed=config.seed,
    )
    model = result.model
    metadata = {
        "method": config.method,
        "config": config.to_dict(),
        "env_id": meta["env_id"],
        "env_kwargs": meta["env_kwargs"],
        "obs_shape": meta["obs_shape"],
        "n_actions": meta["n_actions"],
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
        "train_seconds": round(train_seconds, 1),
        "torch_version": torch.__version__,
    }
    written = save_or_recover(out, model.state_dict(), metadata, force, Path(data_path))
    return ReprRun(out, written, model)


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
