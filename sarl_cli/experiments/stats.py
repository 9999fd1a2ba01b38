"""What a report reads from run folders: each seed's evaluations and learning curve, and
bootstrap statistics over seeds. The claims (:mod:`sarl_cli.experiments.claims`) and the
report (:mod:`sarl_cli.experiments.report`) turn these numbers into verdicts and tables.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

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


def difference(a: np.ndarray, b: np.ndarray, rng, level: float = 0.95):
    """mean(a) − mean(b) and its ``level`` bootstrap interval, resampling seeds within each
    group."""
    pa = a[rng.integers(len(a), size=(BOOTSTRAP, len(a)))].mean(axis=1)
    pb = b[rng.integers(len(b), size=(BOOTSTRAP, len(b)))].mean(axis=1)
    diffs = pa - pb
    tail = 100 * (1 - level) / 2
    return (
        float(a.mean() - b.mean()),
        float(np.percentile(diffs, tail)),
        float(np.percentile(diffs, 100 - tail)),
    )


def mean_or_dash(values: np.ndarray) -> str:
    finite = values[np.isfinite(values)]
    return f"{finite.mean():.2f}" if len(finite) else "–"
