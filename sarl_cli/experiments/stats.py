"""What a report reads from run folders: each seed's evaluations and learning curve, and
bootstrap statistics over seeds. The claims (:mod:`sarl_cli.experiments.claims`) and the
report (:mod:`sarl_cli.experiments.report`) turn these numbers into verdicts and tables.
"""

from __future__ import annotations

import json
import zlib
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


def reports_success(folder: Path) -> bool:
    """Whether a run folder's evaluations say which episodes succeed (else: the return)."""
    finals = final_evals(folder)
    return bool(finals) and all("success_rate" in f for f in finals)


def return_curves(folder: Path) -> list[list[tuple[int, float]]]:
    return [[(e["env_step"], e["mean_return"]) for e in evals] for evals in seed_evals(folder)]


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


def bootstrap_means(values: np.ndarray, rng: np.random.Generator, parts: int = 1) -> np.ndarray:
    """:data:`BOOTSTRAP` resampled means of per-seed ``values``. With ``parts`` > 1 the seeds
    came from that many representation seeds (seed k from representation k mod ``parts``) and
    the bootstrap has two levels: resample the representations, then the seeds within each."""
    if parts == 1:
        return values[rng.integers(len(values), size=(BOOTSTRAP, len(values)))].mean(axis=1)
    shares = [values[r::parts] for r in range(parts)]
    sizes = np.array([len(share) for share in shares])
    padded = np.zeros((parts, sizes.max()))
    for r, share in enumerate(shares):
        padded[r, : len(share)] = share
    chosen = rng.integers(parts, size=(BOOTSTRAP, parts))  # representations, with replacement
    total, count = np.zeros(BOOTSTRAP), np.zeros(BOOTSTRAP)
    for slot in range(parts):  # then each drawn representation's seeds, with replacement
        rows, n = chosen[:, slot], sizes[chosen[:, slot]]
        picks = (rng.random((BOOTSTRAP, sizes.max())) * n[:, None]).astype(int)
        inside = np.arange(sizes.max()) < n[:, None]
        total += (padded[rows[:, None], picks] * inside).sum(axis=1)
        count += n
    return total / count


def quantity_rng(folder: Path, quantity: str) -> np.random.Generator:
    """The bootstrap generator of one reported quantity of one run folder (``final``,
    ``curve``), seeded by both names: wherever a report quotes that quantity, it quotes the
    same interval, whatever was computed before it."""
    return np.random.default_rng(zlib.crc32(f"{folder.name}:{quantity}".encode()))


def interval(values: np.ndarray, rng: np.random.Generator, parts: int = 1) -> tuple[float, float]:
    means = bootstrap_means(values, rng, parts)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def difference(a: np.ndarray, b: np.ndarray, rng, level: float = 0.95, parts=(1, 1)):
    """mean(a) − mean(b) and its ``level`` bootstrap interval, resampling each group's seeds
    (over two levels where its ``parts`` representation seeds are more than one)."""
    diffs = bootstrap_means(a, rng, parts[0]) - bootstrap_means(b, rng, parts[1])
    return (float(a.mean() - b.mean()), *percentiles(diffs, level))


def paired_difference(a: np.ndarray, b: np.ndarray, rng, level: float = 0.95, parts: int = 1):
    """mean(a − b) of two groups whose seed k pairs (the same representation, policy seed and
    evaluation starts), and its ``level`` bootstrap interval, resampling the pairs (over two
    levels where ``parts`` representation seeds are more than one)."""
    change = a - b
    return (float(change.mean()), *percentiles(bootstrap_means(change, rng, parts), level))


def percentiles(means: np.ndarray, level: float) -> tuple[float, float]:
    """The two-sided ``level`` percentile interval of bootstrap ``means``."""
    tail = 100 * (1 - level) / 2
    return float(np.percentile(means, tail)), float(np.percentile(means, 100 - tail))


def mean_or_dash(values: np.ndarray) -> str:
    finite = values[np.isfinite(values)]
    return f"{finite.mean():.2f}" if len(finite) else "–"
