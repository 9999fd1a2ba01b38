"""``sarl fit-repr``: learn a state (and action) representation from a dataset."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sarl_cli.commands.common import DeviceOption, parse_key_values
from sarl_cli.console import console, say
from sarl_cli.errors import UsageError
from sarl_cli.paths import DATASET_DIR
from sarl_cli.repr_config import ReprConfig
from sarl_cli.settings import setting_help

_REPR = ReprConfig()


def _repr_help(name: str) -> str:
    return setting_help(ReprConfig, name)


def fit_repr(
    method: Annotated[str, typer.Option(help=_repr_help("method"))] = _REPR.method,
    data: Annotated[Path, typer.Option(help="Dataset store from `sarl collect`.")] = DATASET_DIR
    / "maze6.zarr",
    epochs: Annotated[int, typer.Option(help=_repr_help("epochs"))] = _REPR.epochs,
    patience: Annotated[int | None, typer.Option(help=_repr_help("patience"))] = None,
    min_rel_delta: Annotated[
        float, typer.Option(help=_repr_help("min_rel_delta"))
    ] = _REPR.min_rel_delta,
    min_delta: Annotated[float, typer.Option(help=_repr_help("min_delta"))] = _REPR.min_delta,
    batch_size: Annotated[int, typer.Option(help=_repr_help("batch_size"))] = _REPR.batch_size,
    lr: Annotated[float, typer.Option(help=_repr_help("lr"))] = _REPR.lr,
    latent_dim: Annotated[int, typer.Option(help=_repr_help("latent_dim"))] = _REPR.latent_dim,
    action_dim: Annotated[int, typer.Option(help=_repr_help("action_dim"))] = _REPR.action_dim,
    seed: Annotated[int, typer.Option(help=_repr_help("seed"))] = _REPR.seed,
    device: DeviceOption = "auto",
    precision: Annotated[str, typer.Option(help=_repr_help("precision"))] = _REPR.precision,
    compile_: Annotated[
        bool | None,
        typer.Option(
            "--compile/--no-compile",
            help="torch.compile the training step and the held-out evaluation (prints its "
            "compile time; continues eagerly, in one line, if compilation fails). Default: "
            "off: on the machines measured, the compile time is not paid back within the "
            "first epoch (the guide's Performance page).",
        ),
    ] = None,
    bf16: Annotated[
        bool | None,
        typer.Option("--bf16/--no-bf16", hidden=True, help="Deprecated: --precision bf16|fp32."),
    ] = None,
    threads: Annotated[
        int | None, typer.Option(help="CPU threads for torch. Default: torch's choice.")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Checkpoint path. Default: runs/repr/<env>-<method>-s<seed>.pt."),
    ] = None,
    force: Annotated[
        bool,
        typer.Option(
            help="Replace an existing checkpoint, and an interrupted fit's <out>.partial "
            "(started over where it is not resumed)."
        ),
    ] = False,
    resume: Annotated[
        bool,
        typer.Option(
            help="Continue the interrupted fit in <out>.partial (written after an epoch, at "
            "most once a minute): "
            "its weights, Adam moments, random streams and history, so it ends as the fit "
            "never stopped would. Refused for a fit of other settings or data (--force starts "
            "over); with none there it starts at epoch 1, so a job that may be stopped can "
            "always pass it."
        ),
    ] = False,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Any other setting as key=value, repeatable: encoder, hinge, squared, "
            "w_transition, w_reward, w_contrastive, w_action, w_reconstruction, eval_fraction, "
            "dedup_frames.",
        ),
    ] = None,
    tensorboard: Annotated[
        bool,
        typer.Option(
            help="Also write TensorBoard events (every loss per epoch, train and held out; "
            "the held-out metrics; the settings) to <out folder>/tensorboard/<out name>/. "
            'Needs pip install tensorboard (or ".[tensorboard]").'
        ),
    ] = False,
    quiet: Annotated[
        bool, typer.Option(help="Print no progress: no bar, no per-epoch lines; only the summary.")
    ] = False,
) -> None:
    """Learn a state (and action) representation from a dataset; prints held-out metrics.

    Off a terminal (a log file, a pipe) it prints one line per epoch to stderr: the mean
    training losses, the held-out total, the time elapsed and left (to where early stopping
    would end the run if the loss improved no further).
    """
    from sarl_cli.data import read_metadata
    from sarl_cli.validation import device_name

    config = (
        ReprConfig(
            method=method,
            epochs=epochs,
            patience=patience,
            min_rel_delta=min_rel_delta,
            min_delta=min_delta,
            batch_size=batch_size,
            lr=lr,
            latent_dim=latent_dim,
            action_dim=action_dim,
            seed=seed,
            precision=precision_option(precision, bf16),
        )
        .replace(**parse_key_values(set_, "--set"))
        .validate()
    )
    if threads is not None and threads <= 0:
        raise UsageError(f"--threads must be positive, got {threads}")
    device_name(device)
    if tensorboard:
        from sarl_cli.tensorboard import require_tensorboard

        require_tensorboard()
    read_metadata(data)  # a missing or foreign dataset fails here, before torch is imported
    import torch

    from sarl_cli.repr.stage import fit_representation
    from sarl_cli.torch_utils import resolve_device

    if threads is not None:
        torch.set_num_threads(threads)
    from sarl_cli.console import stage_progress

    with stage_progress(quiet) as progress:
        run = fit_representation(
            data,
            config,
            resolve_device(device),
            out,
            force,
            progress,
            tensorboard,
            compile=compile_,
            note=lambda text: say(text, err=True),  # shown even with --quiet
            resume=resume,
        )
    _print_metrics(run.metadata["metrics"], f"{method} on {run.metadata['env_id']} (held-out)")
    if run.metadata["skipped_metrics"]:
        skipped = ", ".join(run.metadata["skipped_metrics"])
        say(f"note: the dataset has no ground-truth state, so {skipped} are not computed")
    say(f"wrote {run.path}")
    from sarl_cli.repr.train import early_stop_summary

    stopped = early_stop_summary(run.metadata["history"], config, run.metadata["best_epoch"])
    if stopped:
        say(stopped)  # the last line: how this run differs from the paper's schedule


def precision_option(precision: str, bf16: bool | None) -> str:
    """``--precision``, or what the retired ``--bf16``/``--no-bf16`` meant (bf16, fp32)."""
    if bf16 is None:
        return precision
    legacy, flag = ("bf16", "--bf16") if bf16 else ("fp32", "--no-bf16")
    if precision not in (_REPR.precision, legacy):
        raise UsageError(f"{flag} contradicts --precision {precision}")
    say(f"note: {flag} is deprecated; it means --precision {legacy}", err=True)
    return legacy


def _print_metrics(metrics: dict, title: str) -> None:
    from rich.table import Table

    say(title)
    table = Table(show_header=False)
    for key, value in metrics.items():
        table.add_row(key, f"{value:.4f}" if isinstance(value, float) else str(value))
    console.print(table)
