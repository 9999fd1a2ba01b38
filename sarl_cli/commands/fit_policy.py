"""``sarl fit-policy``: policies on a frozen representation, over seeds."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sarl_cli.commands.common import DeviceOption, parse_key_values
from sarl_cli.console import console, say
from sarl_cli.errors import UsageError
from sarl_cli.policy.config import PolicyConfig, with_settings
from sarl_cli.policy.registry import ALGORITHMS
from sarl_cli.settings import setting_help

_POLICY = PolicyConfig()


def fit_policy(
    algo: Annotated[str, typer.Option(help=setting_help(PolicyConfig, "algo"))] = _POLICY.algo,
    repr_: Annotated[
        Path | None,
        typer.Option(
            "--repr",
            help="Representation checkpoint. Default: the newest checkpoint in runs/repr for "
            "--env of the algorithm's method: "
            + ", ".join(f"{e.default_method} ({e.name})" for e in ALGORITHMS.values())
            + ".",
        ),
    ] = None,
    env: Annotated[
        str | None,
        typer.Option(
            help="Env preset or gymnasium id (module:EnvId imports the module). Default: the "
            "representation's env, rebuilt with the wrappers, --pixels and --obs-size its "
            "dataset recorded."
        ),
    ] = None,
    env_kwarg: Annotated[
        list[str] | None,
        typer.Option("--env-kwarg", help="Env argument as key=value, e.g. n_distractors=2."),
    ] = None,
    steps: Annotated[int, typer.Option(help=setting_help(PolicyConfig, "steps"))] = _POLICY.steps,
    seeds: Annotated[int | None, typer.Option(help="Run seeds 0..K-1 (the paper uses 10).")] = None,
    seed: Annotated[int | None, typer.Option(help="Run this one seed.")] = None,
    seed_list: Annotated[
        str | None,
        typer.Option(
            help="Run these seeds, comma-separated (0,3,6,9): a part of a run folder's seeds, "
            "as the reproduction trains each representation seed's share."
        ),
    ] = None,
    workers: Annotated[
        int,
        typer.Option(
            help="Split the seeds into this many batched groups, each in its own worker "
            "process (or Ray task); the seeds of a group step, encode and update together."
        ),
    ] = 1,
    backend: Annotated[str, typer.Option(help="local (processes) or ray (a Ray cluster).")] = (
        "local"
    ),
    address: Annotated[
        str | None, typer.Option(help="Ray cluster address HOST:PORT. Default: a local Ray.")
    ] = None,
    eval_every: Annotated[
        int | None,
        typer.Option(
            help="env steps between greedy evaluations, plus one at the last step. Default: "
            f"{_POLICY.eval_every}, or on "
            "an env whose episodes last 500 env steps or more (DMC's 1000) 5 episodes every "
            "10000 (--set eval_episodes=N sets the episodes)"
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Run folder. Default: runs/policy/<env>-<algo>-<repr method>/."),
    ] = None,
    device: DeviceOption = "auto",
    precision: Annotated[
        str, typer.Option(help=setting_help(PolicyConfig, "encoder_precision"))
    ] = _POLICY.encoder_precision,
    resume: Annotated[
        bool, typer.Option(help="Continue interrupted seeds from their last checkpoint.")
    ] = False,
    force: Annotated[bool, typer.Option(help="Replace existing seed folders.")] = False,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Any other PolicyConfig setting as key=value, repeatable; for sb3:NAME, "
            "its run settings or the SB3 algorithm's keyword arguments (n_steps=256).",
        ),
    ] = None,
    data: Annotated[
        Path | None,
        typer.Option(
            help="plan only: the dataset whose frames become the prototypes. Default: the "
            "representation's own (its recorded path, checked by fingerprint)."
        ),
    ] = None,
    tensorboard: Annotated[
        bool,
        typer.Option(
            help="Also write TensorBoard events per seed (every evaluation field, the update "
            "metrics, each episode's return and length; the settings) to <run "
            'folder>/tensorboard/seed-<k>/. Needs pip install tensorboard (or ".[tensorboard]").'
        ),
    ] = False,
    quiet: Annotated[
        bool,
        typer.Option(help="Print no progress: no bar, no per-evaluation lines; only the summary."),
    ] = False,
) -> None:
    """Learn policies on a frozen representation, over seeds: TD3 on latent actions, or a
    baseline (--algo); on a box of continuous actions, td3 or td3-raw."""
    from sarl_cli.validation import device_name, integer

    every = _POLICY.eval_every if eval_every is None else eval_every
    config = PolicyConfig(algo=algo, steps=steps, eval_every=every, encoder_precision=precision)
    settings = parse_key_values(set_, "--set")
    config = with_settings(config.validate(), settings).validate()
    size_evaluation = eval_every is None and not {"eval_every", "eval_episodes"} & set(settings)
    if sum(option is not None for option in (seeds, seed, seed_list)) > 1:
        raise UsageError("give one of --seeds K, --seed S and --seed-list S,S,...")
    if seed is not None:
        integer("--seed", seed, minimum=0)
    chosen = _parse_seed_list(seed_list) if seed_list is not None else None
    device_name(device)
    if repr_ is not None and not repr_.is_file():
        raise UsageError(f"no representation checkpoint at {repr_}")
    from sarl_cli.policy import stage
    from sarl_cli.precision import resolve_encoder_precision
    from sarl_cli.torch_utils import resolve_device

    warning = resolve_encoder_precision(config.encoder_precision, resolve_device(device)).warning
    if warning:  # once here; every worker loads the encoder in the precision asked for
        say(warning, err=True)
    if tensorboard:
        from sarl_cli.tensorboard import require_tensorboard

        require_tensorboard()
    if chosen is None:
        chosen = list(range(seeds)) if seeds is not None else [seed if seed is not None else 0]
    from sarl_cli.console import stage_progress

    with stage_progress(quiet) as progress:
        run = stage.fit_policies(
            config,
            chosen,
            repr_,
            env,
            parse_key_values(env_kwarg, "--env-kwarg"),
            out,
            workers=workers,
            backend=backend,
            address=address,
            device=str(resolve_device(device)),
            resume=resume,
            force=force,
            progress=progress,
            data=data,
            tensorboard=tensorboard,
            size_evaluation=size_evaluation,
        )
    title = f"{config.algo} on {run.env_id}: last greedy evaluation"
    _print_rows(stage.summarise(run.metas), title)
    say(f"wrote {run.folder}")


def _parse_seed_list(text: str) -> list[int]:
    """``--seed-list 0,3,6,9`` as distinct non-negative seeds, in order."""
    parts = [part.strip() for part in text.split(",")]
    if not all(part.isdigit() for part in parts):
        raise UsageError(
            f"--seed-list takes non-negative integers separated by commas, got {text!r}"
        )
    seeds = [int(part) for part in parts]
    if len(set(seeds)) != len(seeds):
        raise UsageError(f"--seed-list names a seed twice: {text!r}")
    return seeds


def _print_rows(rows: list[dict], title: str) -> None:
    from rich.table import Table

    if not rows:
        return
    say(title)
    table = Table()
    for key in rows[0]:
        table.add_column(key)
    for row in rows:
        table.add_row(*(f"{v:.3f}" if isinstance(v, float) else str(v) for v in row.values()))
    console.print(table)
