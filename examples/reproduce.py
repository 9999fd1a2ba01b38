"""Reproduce the paper end to end: datasets, representations, policies, figures and a report.

    python examples/reproduce.py --scale quick              # about an hour on 2 CPU cores
    python examples/reproduce.py --scale paper --device cuda
    python examples/reproduce.py --scale paper --backend ray --address HOST:PORT

What it runs (the paper's §5; sizes and deviations per scale in ``scales.py``):

- datasets of uniformly random interaction for maze6, maze14, maze5-distractors (without
  distractors), robot3 and robot8;
- representations: the 5 methods × ``repr_seeds`` seeds (3 at paper scale) on maze6, maze14
  and robot8, plus the two that policies need (sarl and mdp-h, seed 0) on maze5-distractors
  and robot3;
- policies: td3 on the sarl representation against dqn on the mdp-h one, ``policy_seeds``
  seeds each, on maze6, maze14, maze5-distractors with 0, 1, 2 and 3 unseen distractors,
  robot3 and robot8; the latent plan on sarl (beyond the paper);
- calibration: dqn on the ``oracle`` (ground-truth state) and ``random`` (frozen random
  encoder) references on every env, which the report uses to decide whether a step budget can
  show a difference between representations at all;
- beyond the paper: td3 on sarl with ``latent_action_decoding=nearest-code`` on maze14 and
  robot8, beside the paper's decoder;
- every result figure of the paper, and ``RESULTS.md`` beside them (``results_report.py``).

Every step is a ``sarl`` command, run in this process and appended to ``<work>/commands.log``,
so any artifact can be rebuilt by hand. A rerun skips each artifact that is finished and whose
inputs still match (dataset recipe; representation config and dataset fingerprint; policy
config and representation SHA-256), resumes interrupted policy seeds, and redoes the rest.
Representations train with ``--precision auto`` (bf16 only where the CPU or GPU computes it
natively); precision, like the device, is how an artifact was computed, so it never makes a
finished one stale (:data:`EXECUTION_SETTINGS`), nor does the ``bf16`` flag older checkpoints
record.
Reuse does not ask which code made an artifact: the report lists the code versions behind its
artifacts and flags those made by other code than its own, and ``--refit-other-code`` redoes
them.
"""

from __future__ import annotations

import argparse
import json
import shlex
import time
from pathlib import Path

import typer
from scales import (
    CALIBRATION_VARIANTS,
    CONTINUOUS_ENV,
    CONTINUOUS_GROUPS,
    DISTRACTORS,
    FIGURE_METHODS,
    POLICY_METHOD,
    REFERENCE_ALGO,
    REMEDIES,
    REMEDY_ENVS,
    SCALES,
    SENSITIVITY,
    SENSITIVITY_ENV,
    UNSEEN_DISTRACTOR_ALGOS,
    PolicyGroup,
    Scale,
    Settings,
)

from sarl_cli.checkpoint import file_sha256, sidecar_path
from sarl_cli.cli import app
from sarl_cli.data import load_dataset, read_metadata
from sarl_cli.envs import resolve_env
from sarl_cli.errors import SarlError
from sarl_cli.methods import ReprConfig
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.run_folder import CHECKPOINT, seed_folder
from sarl_cli.policy.seed_status import COMPLETE, STALE, seed_status
from sarl_cli.provenance import same_code
from sarl_cli.repr.config import LEARNED_METHODS, REFERENCE_METHODS
from sarl_cli.repr.stage import configure_for


def as_set_value(value: str | float | int | bool) -> str:
    """A setting as ``sarl fit-policy --set`` reads it back: JSON (``true``, ``0.0001``), or
    the text itself for a string."""
    return value if isinstance(value, str) else json.dumps(value)


def dataset_up_to_date(path: Path, env_id: str, samples: int, seed: int = 0) -> bool:
    """A complete store of this recipe (a half-written or foreign one is rebuilt)."""
    try:
        meta = read_metadata(path)
    except SarlError:
        return False
    return (meta["env_id"], meta["n_transitions"], meta["seed"]) == (env_id, samples, seed)


def representation_up_to_date(path: Path, config: ReprConfig, dataset: Path) -> bool:
    """A checkpoint trained with exactly ``config`` on ``dataset`` as it is now: the same
    fingerprint, and the config as the method configures it on that data (the references fix
    their latent size, action size and epochs from it)."""
    sidecar = path.with_name(path.name + ".json")
    if not (path.exists() and sidecar.exists()):
        return False
    meta = json.loads(sidecar.read_text())
    data = load_dataset(dataset)
    configured, _ = configure_for(config, data, dataset)
    try:  # a setting added since the checkpoint was written counts at its default
        trained = ReprConfig.from_checkpoint(meta["config"])
    except TypeError:  # a setting that no longer exists
        return False
    inputs = (what_it_computes(trained), meta["inputs"]["dataset"]["fingerprint"])
    return inputs == (what_it_computes(configured), data.meta["fingerprint"])


#: Settings of how a representation computes, not what: like ``--device``, never a reason to
#: redo a finished one (a bf16 representation is as good as an fp32 one; each machine picks).
EXECUTION_SETTINGS = ("precision",)


def what_it_computes(config: ReprConfig) -> dict:
    """``config`` as a dict without :data:`EXECUTION_SETTINGS`."""
    return {k: v for k, v in config.to_dict().items() if k not in EXECUTION_SETTINGS}


def artifact_code(path: Path) -> dict | None:
    """The code an artifact records (a dataset store's attributes, a checkpoint's sidecar);
    None where it records none (made before sarl recorded its code) or cannot be read."""
    try:
        if path.is_dir():
            return read_metadata(path).get("code")
        return json.loads(sidecar_path(path).read_text()).get("code")
    except (SarlError, OSError, ValueError, AttributeError):
        return None


def policy_state(folder: Path, seeds: int, config: PolicyConfig, repr_sha: str) -> str:
    """``done`` when every seed finished on these inputs; ``restart`` when any seed is stale
    for them (other settings, another representation, a partial run sarl cannot resume); else
    ``resume``. sarl's own rule, the one ``fit-policy --resume`` applies (:func:`seed_status`)."""
    states = [
        seed_status(seed_folder(folder, seed), config.replace(seed=seed), repr_sha).state
        for seed in range(seeds)
    ]
    if STALE in states:
        return "restart"
    return "done" if all(state == COMPLETE for state in states) else "resume"


class Reproduction:
    """Runs the experiments of one scale in ``work``; figures and the report go to ``report``."""

    def __init__(self, scale: Scale, work: Path, figures: Path, args: argparse.Namespace):
        self.scale, self.work, self.figures = scale, work, figures
        self.device = args.device
        self.parallel = ["--workers", str(args.workers)]
        if args.backend == "ray":
            self.parallel = ["--backend", "ray"] + (
                ["--address", args.address] if args.address else []
            )
        self.log = work / "commands.log"
        self.skipped = 0
        #: Redo finished artifacts that other code made (default: reuse them, and say so).
        self.refit_other_code = getattr(args, "refit_other_code", False)
        self.refit: list[Path] = []  # what this run redid because other code had made it
        self.up_to_date: dict[tuple, bool] = {}  # repr_up_to_date's answers

    # -- plumbing -------------------------------------------------------------------------
    def sarl(self, *args: str) -> None:
        """Run one ``sarl`` command in this process; stop the reproduction if it fails."""
        line = "sarl " + shlex.join(args)
        print(f"\n$ {line}", flush=True)
        started = time.perf_counter()
        code = typer.main.get_command(app).main(list(args), prog_name="sarl", standalone_mode=False)
        with open(self.log, "a") as fh:
            fh.write(f"{line}  # {time.perf_counter() - started:.0f} s\n")
        if code:
            raise SystemExit(f"stopped: `{line}` exited with {code}")

    def skip(self, what: str) -> None:
        self.skipped += 1
        print(f"  up to date: {what}")

    def redo_other_code(self, *paths: Path) -> bool:
        """With ``--refit-other-code``: whether any of these finished artifacts was made by
        other code than this (then it is redone, and the report says so)."""
        other = [p for p in paths if p.exists() and not same_code(artifact_code(p))]
        if not (self.refit_other_code and other):
            return False
        self.refit += other
        print(f"  made by other code, redoing: {other[0]}")
        return True

    def dataset(self, env: str) -> Path:
        return self.work / "datasets" / f"{env}.zarr"

    def representation(self, env: str, method: str, seed: int) -> Path:
        return self.work / "runs" / "repr" / f"{env}-{method}-s{seed}.pt"

    def policy_folder(self, group: PolicyGroup) -> Path:
        return self.work / "runs" / "policy" / group.name

    def group(self, env: str, algo: str, distractors: int | None = None, **kwargs) -> PolicyGroup:
        """The paper's group of ``algo`` on ``env`` (its default representation), or another."""
        kwargs.setdefault("method", POLICY_METHOD[algo])
        return PolicyGroup(env, algo, distractors=distractors, **kwargs)

    # -- stages ---------------------------------------------------------------------------
    def collect(self) -> None:
        for env in self.scale.envs:
            path, samples = self.dataset(env), self.scale.samples[env]
            fresh = dataset_up_to_date(path, resolve_env(env).env_id, samples)
            if fresh and not self.redo_other_code(path):
                self.skip(str(path))
                continue
            self.sarl(
                "collect", "--env", env, "--samples", str(samples), "--out", str(path), "--force"
            )

    def repr_jobs(self) -> list[tuple[str, str, int]]:
        scale = self.scale
        jobs = [
            (env, m, s)
            for env in scale.repr_envs
            for m in LEARNED_METHODS
            for s in range(scale.repr_seeds[env])
        ]
        extra = [
            (env, m, 0)
            for env in scale.envs
            if env not in scale.repr_envs
            for m in dict.fromkeys(POLICY_METHOD.values())
        ]
        references = [(env, m, 0) for env in scale.envs for m in REFERENCE_METHODS]
        return jobs + extra + references

    def repr_config(self, env: str, method: str, seed: int) -> ReprConfig:
        return ReprConfig(
            method=method, epochs=self.scale.epochs[env], seed=seed, precision="auto"
        ).replace(patience=0, min_delta=0.0, min_rel_delta=0.0)  # pinned: a default changes no run

    def repr_up_to_date(self, env: str, method: str, seed: int) -> bool:
        """Whether the representation is made, on the scale's current data and settings (False
        where the store or checkpoint is missing, half-written or of an older format). Cached
        per state of the files, since a report asks for each representation many times."""
        out, data = self.representation(env, method, seed), self.dataset(env)
        files = (out, sidecar_path(out), data)
        key = (out, *(p.stat().st_mtime_ns if p.exists() else None for p in files))
        if key not in self.up_to_date:
            config = self.repr_config(env, method, seed)
            try:
                self.up_to_date[key] = representation_up_to_date(out, config, data)
            except (SarlError, OSError, KeyError, ValueError):
                self.up_to_date[key] = False
        return self.up_to_date[key]

    def fit_representations(self) -> None:
        for env, method, seed in self.repr_jobs():
            out = self.representation(env, method, seed)
            config = self.repr_config(env, method, seed)
            if self.repr_up_to_date(env, method, seed) and not self.redo_other_code(out):
                self.skip(str(out))
                continue
            self.sarl(
                "fit-repr",
                "--method",
                method,
                "--data",
                str(self.dataset(env)),
                "--epochs",
                str(config.epochs),
                "--patience",  # 0: every scale runs its fixed epoch count, the paper's included
                str(config.patience),
                "--min-delta",
                str(config.min_delta),
                "--min-rel-delta",
                str(config.min_rel_delta),
                "--seed",
                str(seed),
                "--precision",  # auto: bf16 only where the CPU or GPU computes it natively
                config.precision,
                "--device",
                self.device,
                "--out",
                str(out),
                "--force",
            )

    def seed_checkpoints(self, group: PolicyGroup) -> list[Path]:
        return [
            seed_folder(self.policy_folder(group), seed) / CHECKPOINT
            for seed in range(self.scale.policy_seeds)
        ]

    def artifacts(self) -> list[Path]:
        """Every dataset, representation and policy seed checkpoint of the scale, as paths
        (made or not yet)."""
        datasets = [self.dataset(env) for env in self.scale.envs]
        representations = [self.representation(*job) for job in self.repr_jobs()]
        seeds = [path for group in self.policy_groups() for path in self.seed_checkpoints(group)]
        return datasets + representations + seeds

    def policy_groups(self, env: str | None = None) -> list[PolicyGroup]:
        """Every policy group (of one env if given): the paper's, the references', the
        remedies', and claim 2's sensitivity groups where the scale runs them."""
        groups = []
        for name in self.scale.envs if env is None else (env,):
            if name == CONTINUOUS_ENV:
                groups += [
                    PolicyGroup(name, algo, method, role="continuous")
                    for algo, method in CONTINUOUS_GROUPS
                ]
                continue
            counts = DISTRACTORS if name == "maze5-distractors" else (None,)
            groups += [
                self.group(name, algo, n)
                for n in counts
                for algo in POLICY_METHOD
                if not n or algo in UNSEEN_DISTRACTOR_ALGOS
            ]
            groups += [
                self.group(name, REFERENCE_ALGO, counts[0], method=m, role="reference")
                for m in REFERENCE_METHODS
            ]
            if name in self.scale.oracle_curve_steps:
                steps = self.scale.oracle_curve_steps[name]
                groups.append(self.oracle_curve(name, counts[0], steps))
            if name in self.scale.calibration_variant_envs:
                groups += [
                    self.calibration_variant(name, counts[0], tag) for tag in CALIBRATION_VARIANTS
                ]
            if name in REMEDY_ENVS:
                groups += [
                    self.group(name, "td3", settings=settings, role="beyond", remedy=remedy)
                    for remedy, settings in REMEDIES.items()
                ]
            if name == SENSITIVITY_ENV and self.scale.sensitivity:
                groups += self.sensitivity_groups()
        return groups

    def sensitivity_groups(self) -> list[PolicyGroup]:
        """Claim 2's comparison with one setting changed at a time (:data:`SENSITIVITY`)."""
        return [
            self.group(SENSITIVITY_ENV, algo, settings=settings, role="sensitivity", remedy=tag)
            for tag, (algo, settings) in SENSITIVITY.items()
        ]

    def oracle_curve(self, env: str, distractors: int | None, steps: int) -> PolicyGroup:
        """The oracle's calibration run for ``steps`` beyond the budget."""
        return self.group(
            env, REFERENCE_ALGO, distractors, method="oracle", role="curve", steps=steps
        )

    def calibration_variant(self, env: str, distractors: int | None, tag: str) -> PolicyGroup:
        """The oracle's calibration with :data:`CALIBRATION_VARIANTS`' settings in place of the
        scale's (Table 2's, where the scale deviates from it)."""
        settings = CALIBRATION_VARIANTS[tag][1]
        return self.group(
            env,
            REFERENCE_ALGO,
            distractors,
            method="oracle",
            settings=settings,
            role="reference",
            remedy=tag,
        )

    def settings(self, group: PolicyGroup) -> Settings:
        """What the group changes from the paper: the scale's deviations on its env for its
        algorithm, then the group's own changes (which win)."""
        deviation = self.scale.deviation_settings(group.env, group.algo)
        return tuple(dict(deviation + group.settings).items())

    def policy_config(self, group: PolicyGroup) -> PolicyConfig:
        budget = self.scale.policy_steps[group.env]
        return PolicyConfig(
            algo=group.algo,
            steps=group.steps or budget,
            eval_every=budget // self.scale.evals_per_run,  # one grid, so curves line up
            eval_episodes=self.scale.eval_episodes,
        ).replace(**dict(self.settings(group)))

    def group_state(self, group: PolicyGroup) -> str:
        """:func:`policy_state` of the group on the scale's current settings and
        representation (``restart`` where that representation is not up to date)."""
        rep = self.representation(group.env, group.method, 0)
        if not self.repr_up_to_date(group.env, group.method, 0):
            return "restart"
        config = self.policy_config(group)
        folder = self.policy_folder(group)
        return policy_state(folder, self.scale.policy_seeds, config, file_sha256(rep))

    def fit_policies(self) -> None:
        for group in self.policy_groups():
            folder = self.policy_folder(group)
            rep = self.representation(group.env, group.method, 0)
            config = self.policy_config(group)
            state = self.group_state(group)
            if state != "restart" and self.redo_other_code(*self.seed_checkpoints(group)):
                state = "restart"
            if state == "done":
                self.skip(str(folder))
                continue
            distractors = group.distractors
            kwargs = [] if distractors is None else ["--env-kwarg", f"n_distractors={distractors}"]
            kwargs += [f"--set={key}={as_set_value(value)}" for key, value in self.settings(group)]
            self.sarl(
                "fit-policy",
                "--algo",
                group.algo,
                "--repr",
                str(rep),
                "--env",
                group.env,
                *kwargs,
                "--steps",
                str(config.steps),
                "--seeds",
                str(self.scale.policy_seeds),
                "--eval-every",
                str(config.eval_every),
                "--set",
                f"eval_episodes={config.eval_episodes}",
                *self.parallel,
                "--device",
                self.device,
                "--out",
                str(folder),
                "--resume" if state == "resume" else "--force",
            )

    def plot(self) -> None:
        """The paper's result figures, redrawn every run (they take seconds)."""
        out = ["--out", str(self.figures), "--force"]
        for env in self.scale.repr_envs:
            reps = [str(self.representation(env, m, 0)) for m in FIGURE_METHODS]
            self.sarl("plot", "compare", *reps, "--kind", "pca", "--name", f"pca-{env}", *out)
        for kind in ("actions", "transitions") if "maze14" in self.scale.repr_envs else ():
            self.sarl(
                "plot",
                "compare",
                str(self.representation("maze14", "sarl", 0)),
                "--kind",
                kind,
                "--name",
                f"{kind}-maze14",
                *out,
            )
        for env in self.scale.envs:
            folders = [str(self.policy_folder(g)) for g in self.policy_groups(env)]
            self.sarl("plot", "curves", *folders, "--name", f"curves-{env}", *out)


def default_report(scale: str) -> Path:
    """``RESULTS.md`` for the decisive scale, ``RESULTS-<scale>.md`` for the others, so a
    scale's report never overwrites another's."""
    name = "RESULTS.md" if scale == "decisive" else f"RESULTS-{scale}.md"
    return Path(__file__).parent / name


def figures_beside(report: Path) -> Path:
    """``figures/`` beside ``RESULTS.md``; ``figures-<scale>/`` beside ``RESULTS-<scale>.md``."""
    suffix = report.stem.removeprefix("RESULTS")
    return report.parent / f"figures{suffix}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="; ".join(f"{name}: {s.expected}" for name, s in SCALES.items()),
    )
    parser.add_argument("--scale", choices=SCALES, default="quick")
    parser.add_argument(
        "--work",
        type=Path,
        default=None,
        help="folder for datasets and runs (default: runs/reproduce-<scale>)",
    )
    parser.add_argument(
        "--report",
        type=Path,
        default=None,
        help="the report to write (default: examples/RESULTS.md for the decisive scale, "
        "examples/RESULTS-<scale>.md for the others); its figures go to figures/ beside it "
        "(figures-<scale>/ for a RESULTS-<scale>.md)",
    )
    parser.add_argument("--device", default="auto", help="auto, cpu or cuda")
    parser.add_argument("--workers", type=int, default=2, help="local processes for policy seeds")
    parser.add_argument("--backend", choices=["local", "ray"], default="local")
    parser.add_argument("--address", default=None, help="Ray cluster HOST:PORT")
    parser.add_argument(
        "--refit-other-code",
        action="store_true",
        help="redo finished artifacts made by other code than this sarl's (default: reuse "
        "them; the report lists which code made what)",
    )
    args = parser.parse_args()
    scale = SCALES[args.scale]
    work = args.work or Path("runs") / f"reproduce-{args.scale}"
    work.mkdir(parents=True, exist_ok=True)
    report = args.report or default_report(args.scale)
    run = Reproduction(scale, work, figures_beside(report), args)
    started = time.perf_counter()
    for stage in (run.collect, run.fit_representations, run.fit_policies, run.plot):
        stage()
    minutes = (time.perf_counter() - started) / 60
    from results_report import write_report

    write_report(run, args.scale, minutes, report)
    print(f"\nwrote {report} ({minutes:.1f} min, {run.skipped} artifacts up to date)")


if __name__ == "__main__":
    main()
