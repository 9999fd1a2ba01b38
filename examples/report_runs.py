"""What the results report reads from run folders: each seed's evaluations and learning
curve, bootstrap statistics over seeds, and which runs are not finished yet.

Kept apart from ``results_report.py``, which turns these numbers into the report's claims,
tables and sections.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sarl_cli.checkpoint import sidecar_path
from sarl_cli.plotting.curves import best_of, load_group
from sarl_cli.policy.run_folder import EVALS, seed_folders

BOOTSTRAP = 4000


def curve_stats(folder: Path) -> tuple[np.ndarray, float, bool]:
    """From one read of the logs: per seed, the mean of its learning curve over training; the
    same over the best 3 seeds (the paper's statistic); and whether lower is better (mazes)."""
    group = load_group(folder)
    per_seed = np.nanmean(group.curves, axis=1)
    return per_seed, float(np.nanmean(best_of(group))), group.lower_is_better


def seed_evals(folder: Path) -> list[list[dict]]:
    """Per seed with evaluations, its greedy evaluations in order."""
    runs = []
    for seed in seed_folders(folder):
        lines = (seed / EVALS).read_text().splitlines()
        if lines:
            runs.append([json.loads(line) for line in lines])
    return runs


def final_evals(folder: Path) -> list[dict]:
    return [evals[-1] for evals in seed_evals(folder)]


def final_outcome(finals: list[dict]) -> tuple[str, np.ndarray]:
    """The final greedy evaluations' outcome: the success rate where the env says which
    episodes succeed, else (most third-party envs: Acrobot, CartPole) the mean return."""
    if finals and all("success_rate" in f for f in finals):
        return "success", np.array([f["success_rate"] for f in finals])
    return "return", np.array([f["mean_return"] for f in finals])


def success_curves(folder: Path) -> list[list[tuple[int, float]]]:
    return [[(e["env_step"], e["success_rate"]) for e in evals] for evals in seed_evals(folder)]


def interval(values: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    picks = rng.integers(len(values), size=(BOOTSTRAP, len(values)))
    means = values[picks].mean(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def difference(a: np.ndarray, b: np.ndarray, rng) -> tuple[float, float, float]:
    """mean(a) − mean(b) and its 95% bootstrap interval, resampling seeds within each group."""
    pa = a[rng.integers(len(a), size=(BOOTSTRAP, len(a)))].mean(axis=1)
    pb = b[rng.integers(len(b), size=(BOOTSTRAP, len(b)))].mean(axis=1)
    diffs = pa - pb
    return (
        float(a.mean() - b.mean()),
        float(np.percentile(diffs, 2.5)),
        float(np.percentile(diffs, 97.5)),
    )


def mean_or_dash(values: np.ndarray) -> str:
    finite = values[np.isfinite(values)]
    return f"{finite.mean():.2f}" if len(finite) else "–"


#: A claim whose runs are not all finished: the report can be written (and committed) while a
#: long scale is still running, and a rerun of ``reproduce.py`` resumes them.
WAITING = "not decided yet"


def seeds_complete(run, group) -> int:
    """How many of a group's seeds have finished their budget on the scale's current inputs:
    none where any seed was made with other settings or another representation (a scale
    resized before it reran), so old runs are never tabled under new headings."""
    if run.group_state(group) == "restart":
        return 0
    done = 0
    for path in run.seed_checkpoints(group):
        sidecar = sidecar_path(path)
        done += sidecar.exists() and json.loads(sidecar.read_text())["progress"]["complete"]
    return done


def waiting_for(run, groups=(), reprs=()) -> list[str]:
    """The representations ((env, method), seed 0) and policy groups that are not finished on
    the scale's current inputs."""
    missing = [
        f"`{run.representation(env, method, 0).name}`"
        for env, method in reprs
        if not run.repr_up_to_date(env, method, 0)
    ]
    for group in groups:
        done = seeds_complete(run, group)
        if done < run.scale.policy_seeds:
            name = run.policy_folder(group).name
            missing.append(f"`{name}` ({done} of {run.scale.policy_seeds} seeds)")
    return missing


def pending(missing: list[str]) -> tuple[str, str]:
    """The verdict of a claim whose runs are not all finished."""
    return WAITING, (
        f"Not finished yet: {', '.join(missing)}. Rerun the same `reproduce.py` command to "
        "resume them."
    )
