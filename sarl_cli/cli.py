"""The ``sarl`` command line: thin commands that turn options into a config and call a stage.

Expected failures (:class:`~sarl_cli.errors.SarlError`) become one line on stderr and a non-zero
exit code; anything else is a bug and keeps its traceback. Every line shows the user's text
(paths, ids, settings, error texts) as typed: it goes through :func:`~sarl_cli.console.say` or
a markup-free console, never through rich markup.
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path
from typing import Annotated, Any

import typer

from sarl_cli.console import console, say
from sarl_cli.envs.registry import PRESETS
from sarl_cli.errors import SarlError, UsageError
from sarl_cli.paths import DATASET_DIR, FIGURE_DIR, REPR_DIR
from sarl_cli.policy.config import PolicyConfig, with_settings
from sarl_cli.policy.registry import ALGORITHMS
from sarl_cli.repr.config import ReprConfig
from sarl_cli.settings import setting_help

app = typer.Typer(
    name="sarl",
    help=(
        "Learn low-dimensional state and action representations with MDP-homomorphism "
        "losses, then learn policies in the latent spaces.\n\n"
        "Stages: collect -> fit-repr -> fit-policy -> plot. Each reads the files the previous "
        "one wrote; with defaults, `sarl collect --env maze6`, `sarl fit-repr` and "
        "`sarl plot pca` chain in a fresh folder."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain click help: rich help would mark every flag (--help included) as taking <bool>.
    rich_markup_mode=None,
)


#: What Ctrl-C leaves behind, per command (others write atomically, so nothing).
INTERRUPTED = {"fit_policy": "finished checkpoints are kept; rerun with --resume to continue"}


def _reports_errors(command):
    """Turn SarlError into one line, ``error:`` in red, and its exit code; Ctrl-C into exit 130."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except SarlError as exc:
            say(("error:", "bold red"), f" {exc}", err=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            left = INTERRUPTED.get(command.__name__, "nothing was written")
            say(("interrupted", "bold red"), f"; {left}", err=True)
            raise typer.Exit(130) from None

    return wrapper


def parse_key_values(pairs: list[str] | None, option: str) -> dict[str, Any]:
    """``["size=6", "goal=[2,3]"]`` -> ``{"size": 6, "goal": [2, 3]}``; values are JSON or text."""
    parsed: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, raw = pair.partition("=")
        if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise UsageError(f"{option} expects key=value, got {pair!r}")
        try:
            parsed[key] = json.loads(raw)
        except json.JSONDecodeError:
            parsed[key] = raw
    return parsed


def default_dataset_path(env_name: str) -> Path:
    """``datasets/<env>.zarr`` relative to the working folder (ids like sarl/Maze-v0 -> Maze-v0,
    minigrid:MiniGrid-Empty-8x8-v0 -> MiniGrid-Empty-8x8-v0, ale_py:ALE/Pong-v5 -> Pong-v5)."""
    return DATASET_DIR / f"{env_name.rpartition(':')[2].rsplit('/', 1)[-1]}.zarr"


@app.command()
@_reports_errors
def collect(
    env: Annotated[
        str,
        typer.Option(
            help=f"Preset ({', '.join(PRESETS)}) or any registered gymnasium id "
            "(CartPole-v1); module:EnvId imports the module first "
            "(minigrid:MiniGrid-Empty-8x8-v0, ale_py:ALE/Pong-v5, my_envs:MyEnv-v0)."
        ),
    ] = "maze6",
    samples: Annotated[
        int | None,
        typer.Option(help="Number of transitions. Default: the preset's recipe size."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of starts, actions and distractors.")] = 0,
    out: Annotated[
        Path | None, typer.Option(help="Output store. Default: datasets/<env>.zarr.")
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing output store.")] = False,
    env_kwarg: Annotated[
        list[str] | None,
        typer.Option(
            "--env-kwarg",
            help="Env argument as key=value (JSON values), repeatable, e.g. n_distractors=2.",
        ),
    ] = None,
    n_envs: Annotated[
        int, typer.Option(help="Envs stepped together; part of what the seed reproduces.")
    ] = 32,
    max_bytes: Annotated[
        str | None,
        typer.Option(
            help="Largest store to write, e.g. 500M or 20G. The estimate is the uncompressed "
            "size (an upper bound on disk, and what fit-repr holds in RAM). Default: the free "
            "space on the output's disk."
        ),
    ] = None,
    wrapper: Annotated[
        list[str] | None,
        typer.Option(
            "--wrapper",
            help="Gymnasium wrapper module:Class applied to the env, repeatable, in order "
            "(e.g. minigrid.wrappers:RGBImgObsWrapper). Recorded in the dataset; every later "
            "stage applies the same ones.",
        ),
    ] = None,
    wrapper_kwarg: Annotated[
        list[str] | None,
        typer.Option(
            "--wrapper-kwarg",
            help="Wrapper argument as key=value (JSON values), repeatable; with several "
            "wrappers, WRAPPER.key=value names which, by class name or 1-based position "
            "(RGBImgObsWrapper.tile_size=8).",
        ),
    ] = None,
    pixels: Annotated[
        bool,
        typer.Option(
            help="Learn from render() frames (render_mode rgb_array) for envs whose "
            "observation is not an image; a vector observation becomes the ground-truth state."
        ),
    ] = False,
    obs_size: Annotated[
        str | None,
        typer.Option(
            help="Resize frames to N x N, or H x W written HxW (84x96): area averaging "
            "when shrinking, bilinear when growing. Default: the env's own size."
        ),
    ] = None,
    frame_stack: Annotated[
        int,
        typer.Option(
            help="Stack the last K frames along channels (H x W x C*K, oldest first; after a "
            "reset the first frame fills all K). The paper assumes Markovian observations, but "
            "one rendered frame of Pendulum or MountainCar hides the velocities; K = 2 or more "
            "shows them. Recorded in the dataset; every later stage stacks the same way."
        ),
    ] = 1,
    action_repeat: Annotated[
        int | None,
        typer.Option(
            help="Hold each action for N env steps, summing their rewards and rendering "
            "once (DMC's pixel protocol). Recorded in the dataset; every later stage repeats "
            "the same way, and budgets and curves count env steps. Default: the field's repeat "
            "for a dm_control domain (cartpole 8, reacher 4, finger 2, cheetah 4, walker 2, "
            "ball_in_cup 4), else 1."
        ),
    ] = None,
    quiet: Annotated[
        bool, typer.Option(help="Print no progress: no bar, only the summary.")
    ] = False,
) -> None:
    """Collect transitions of a uniformly random policy into a zarr dataset.

    Any gymnasium env with discrete actions, or a flat Box of floats with finite bounds
    (sampled uniformly), works if its observations are HWC uint8 images, or are made so by
    --wrapper, --pixels, --obs-size and --frame-stack (applied in that order and recorded in
    the dataset). Ground truth is info["state"] if the env gives one (or the vector
    observation under --pixels), otherwise absent. Grid mazes (sarl/Maze-v0) are limited to
    25x25 cells: beyond that a 50x50 frame cannot draw every cell as a distinct image.
    """
    from sarl_cli.data.collect import CollectConfig
    from sarl_cli.data.collect import collect as run_collect
    from sarl_cli.envs import resolve_env
    from sarl_cli.envs.action_repeat import default_repeat
    from sarl_cli.envs.third_party import ObsSpec, import_wrapper, parse_obs_size, wrapper_specs
    from sarl_cli.validation import parse_bytes

    obs = ObsSpec(
        wrapper_specs(wrapper or [], wrapper_kwarg or []),
        pixels,
        parse_obs_size(obs_size),
        frame_stack,
        default_repeat(env) if action_repeat is None else action_repeat,
    )
    for spec in obs.wrappers:  # each a gymnasium.Wrapper subclass, before any env is built
        import_wrapper(spec.path)
    resolved = resolve_env(env, parse_key_values(env_kwarg, "--env-kwarg"), obs)
    if samples is None:
        if resolved.preset is None:
            raise UsageError(f"{env} is not a preset: give --samples")
        samples = resolved.preset.default_samples
    out = out if out is not None else default_dataset_path(env)
    limit = parse_bytes("--max-bytes", max_bytes) if max_bytes is not None else None
    config = CollectConfig(n_samples=samples, seed=seed, n_envs=n_envs, max_bytes=limit)
    config.validate()
    from sarl_cli.console import stage_progress

    with stage_progress(quiet) as progress:
        attrs = run_collect(resolved, config, out, force, progress)
    say(
        f"wrote {attrs['n_transitions']} transitions ({attrs['n_episodes']} episodes) "
        f"of {attrs['env_id']} to {out}"
    )


@app.command()
@_reports_errors
def info(
    path: Annotated[
        Path, typer.Argument(help="A dataset store (.zarr) or a checkpoint (.pt) of any stage.")
    ],
) -> None:
    """Print a dataset's or checkpoint's metadata after validating it, with the code that
    made it (sarl version, git commit and dirty flag, or a hash of the installed sources)."""
    from rich.table import Table

    from sarl_cli.provenance import code_version, describe_code, equivalence

    if path.is_file() or path.suffix == ".pt":  # a checkpoint; a dataset store is a folder
        from sarl_cli.checkpoint import load_checkpoint

        attrs = load_checkpoint(path, None)[0]
        if "history" in attrs:  # one record per epoch: the sidecar has them
            attrs["history"] = f"{len(attrs['history'])} epochs (in the .json sidecar)"
        attrs.pop("rng", None)  # a policy's resumable random state
    else:
        from sarl_cli.data import read_metadata

        attrs = read_metadata(path)
    if "code" in attrs or "sarl_version" in attrs:
        kind, why = equivalence(attrs.get("code"))
        whose = {
            "same": "this sarl's code",
            "equivalent": f"equivalent to this sarl's: {why}",
            "other": f"not this sarl's code: {why}",
        }[kind]
        attrs["code"] = f"{describe_code(attrs.get('code'))} ({whose})"
    attrs["code (this sarl)"] = describe_code(code_version())
    say(str(path))  # a line of its own: a title would wrap a long path
    table = Table(show_header=False)
    table.add_column("attribute", no_wrap=True)
    table.add_column("value", overflow="fold")  # a fingerprint is whole, or it is useless
    for key in sorted(attrs):
        value = attrs[key]
        table.add_row(key, json.dumps(value) if not isinstance(value, str) else value)
    console.print(table)


_REPR = ReprConfig()


def _repr_help(name: str) -> str:
    return setting_help(ReprConfig, name)


@app.command("fit-repr")
@_reports_errors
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
    device: Annotated[str, typer.Option(help="auto (cuda if available), cpu or cuda.")] = "auto",
    precision: Annotated[str, typer.Option(help=_repr_help("precision"))] = _REPR.precision,
    compile_: Annotated[
        bool | None,
        typer.Option(
            "--compile/--no-compile",
            help="torch.compile the training step and the held-out evaluation (prints its "
            "compile time; continues eagerly, in one line, if compilation fails). Default: "
            "off; no machine measured so far pays the compile time back within the first "
            "epoch (README, Performance).",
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
    force: Annotated[bool, typer.Option(help="Replace an existing checkpoint.")] = False,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Any other setting as key=value, repeatable: hinge, squared, w_transition, "
            "w_reward, w_contrastive, w_action, w_reconstruction, eval_fraction, dedup_frames.",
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
            precision=_precision_option(precision, bf16),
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


def _precision_option(precision: str, bf16: bool | None) -> str:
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


_POLICY = PolicyConfig()


@app.command("fit-policy")
@_reports_errors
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
            help=f"env steps between greedy evaluations. Default: {_POLICY.eval_every}, or on "
            "an env whose episodes last 500 env steps or more (DMC's 1000) 5 episodes every "
            "10000 (--set eval_episodes=N sets the episodes)"
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Run folder. Default: runs/policy/<env>-<algo>-<repr method>/."),
    ] = None,
    device: Annotated[str, typer.Option(help="auto (cuda if available), cpu or cuda.")] = "auto",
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


plot_app = typer.Typer(
    help="Figures from saved artifacts: PCA of latent spaces, learning curves. PNG and PDF.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
app.add_typer(plot_app, name="plot")

CheckpointArg = Annotated[
    Path | None,
    typer.Argument(help="Representation checkpoint. Default: the newest in runs/repr."),
]
DataOption = Annotated[
    Path | None, typer.Option(help="Dataset to encode. Default: the checkpoint's own dataset.")
]
ComponentsOption = Annotated[
    int | None, typer.Option(help="Principal components, 2 or 3. Default: 2 (mazes), 3 (robot).")
]
MaxPointsOption = Annotated[int, typer.Option(help="Random subsample of transitions to draw.")]
OutOption = Annotated[Path, typer.Option(help="Folder for the PNG, PDF and JSON files.")]
ForceOption = Annotated[bool, typer.Option(help="Replace existing figure files.")]
NameOption = Annotated[
    str | None, typer.Option(help="File name without extension. Default: built from the inputs.")
]


def _latent_figure(kind: str, checkpoints: list[Path], *options) -> None:
    from sarl_cli.plotting.latent import latent_figure_files

    paths = latent_figure_files(kind, checkpoints, *options)
    say(f"wrote {', '.join(str(p) for p in paths)}")


def _checkpoint_or_newest(checkpoint: Path | None) -> Path:
    from sarl_cli.checkpoint import newest_checkpoint

    return checkpoint if checkpoint is not None else newest_checkpoint(REPR_DIR)


def _single_checkpoint_command(kind: str, doc: str):
    def command(
        checkpoint: CheckpointArg = None,
        data: DataOption = None,
        components: ComponentsOption = None,
        max_points: MaxPointsOption = 5000,
        out: OutOption = FIGURE_DIR,
        force: ForceOption = False,
    ) -> None:
        path = _checkpoint_or_newest(checkpoint)
        _latent_figure(
            kind, [path], data, components, max_points, out, force, f"{path.stem}-{kind}"
        )

    command.__doc__ = doc
    plot_app.command(kind)(_reports_errors(command))


_single_checkpoint_command(
    "pca", "PCA of latent states over a dataset, coloured by reward (paper Fig. 5, 9, 11)."
)
_single_checkpoint_command(
    "actions", "PCA of latent actions ψ_e(s̄, a), coloured by action (paper Fig. 6a)."
)
_single_checkpoint_command(
    "transitions", "PCA of latent transitions ΔT(s̄, x), coloured by action (paper Fig. 6b)."
)


@plot_app.command("compare")
@_reports_errors
def plot_compare(
    checkpoints: Annotated[list[Path], typer.Argument(help="Representation checkpoints.")],
    kind: Annotated[str, typer.Option(help="pca, actions or transitions.")] = "pca",
    data: DataOption = None,
    components: ComponentsOption = None,
    max_points: MaxPointsOption = 5000,
    out: OutOption = FIGURE_DIR,
    force: ForceOption = False,
    name: NameOption = None,
) -> None:
    """Side-by-side panels of several checkpoints, one per method (paper Fig. 5)."""
    from sarl_cli.plotting.latent import KINDS

    if kind not in KINDS:
        raise UsageError(f"--kind must be one of {', '.join(KINDS)}, got {kind!r}")
    _latent_figure(kind, checkpoints, data, components, max_points, out, force, name)


@plot_app.command("curves")
@_reports_errors
def plot_curves(
    runs: Annotated[
        list[Path] | None,
        typer.Argument(
            help="Run folders (runs/policy/<env>-<algo>-<method>). Default: the "
            "newest env's run folders."
        ),
    ] = None,
    metric: Annotated[
        str,
        typer.Option(
            help="episode: steps per training episode (mazes) or success ratio (the paper's); "
            "else a field of the greedy evaluations: success_rate, mean_length, mean_return, "
            "or an update metric (critic_loss, actor_loss, q_loss, q_mean)."
        ),
    ] = "episode",
    out: OutOption = FIGURE_DIR,
    force: ForceOption = False,
    name: NameOption = None,
) -> None:
    """Learning curves: best 3 seeds (the paper's statistic) and all seeds with a 95% CI."""
    from sarl_cli.plotting.curves import curves_figure_files

    paths, notes = curves_figure_files(runs or None, metric, out, force, name)
    for note in notes:
        say(f"note: {note}", err=True)
    say(f"wrote {', '.join(str(p) for p in paths)}")


def _scales_epilog() -> str:
    from sarl_cli.experiments.scale import load_scale, scale_names

    return "Scales: " + "; ".join(f"{name}: {load_scale(name).cost}" for name in scale_names())


@app.command(epilog=_scales_epilog())
@_reports_errors
def reproduce(
    scale: Annotated[
        str,
        typer.Option(
            help="A scale of sarl's (smoke, quick, decisive, robot, sensitivity, continuous, "
            "paper; listed below with their costs) or the path of a scale file of the same "
            "shape (sarl_cli/experiments/scales/*.toml)."
        ),
    ] = "quick",
    work: Annotated[
        Path | None,
        typer.Option(
            help="Folder for datasets, runs and commands.log. Default: runs/reproduce-<scale>."
        ),
    ] = None,
    report: Annotated[
        Path | None,
        typer.Option(
            help="The report to write; its figures go to figures/ beside it "
            "(figures-<scale>/ beside a RESULTS-<scale>.md). Default: <work>/RESULTS.md."
        ),
    ] = None,
    jobs: Annotated[
        int,
        typer.Option(
            help="Independent tasks run at once (a dataset, a representation, a "
            "policy group, a figure); each prints to <work>/logs/ when above 1."
        ),
    ] = 1,
    workers: Annotated[
        int, typer.Option(help="Local processes for the seeds of each policy group.")
    ] = 2,
    backend: Annotated[
        str,
        typer.Option(
            help="local, or ray: every task a Ray task after its inputs' tasks, "
            "so a cluster runs independent fits at once (the work folder must "
            "be on a file system every node shares)."
        ),
    ] = "local",
    address: Annotated[
        str | None,
        typer.Option(help="Ray cluster HOST:PORT (--backend ray). Default: a local Ray instance."),
    ] = None,
    device: Annotated[str, typer.Option(help="auto (cuda if available), cpu or cuda.")] = "auto",
    refit_other_code: Annotated[
        bool,
        typer.Option(
            help="Redo finished artifacts made by other code than this sarl's. "
            "Default: reuse them; the report lists which code made what."
        ),
    ] = False,
    report_only: Annotated[
        bool,
        typer.Option(
            help="Run nothing: rewrite the report from the finished artifacts "
            "(a claim whose runs are unfinished reads 'not decided yet')."
        ),
    ] = False,
) -> None:
    """Reproduce the paper at a scale: datasets, representations, policies, figures and a
    report with a verdict per claim. A rerun runs only what is not finished on its inputs and
    resumes interrupted policy seeds; every command it runs is appended to
    <work>/commands.log."""
    from sarl_cli.experiments.driver import Request
    from sarl_cli.experiments.driver import reproduce as run_reproduction
    from sarl_cli.experiments.tasks import Execution
    from sarl_cli.validation import device_name, integer

    execution = Execution(device_name(device), integer("--workers", workers, 1), refit_other_code)
    jobs = integer("--jobs", jobs, 1)
    run_reproduction(Request(scale, work, report, jobs, backend, address, execution, report_only))


def main() -> None:
    """Entry point of the ``sarl`` console script."""
    app()
