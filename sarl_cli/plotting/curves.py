"""Learning curves of policy runs (the paper's Fig. 7 and 10).

For mazes the curve is the average number of steps per training episode, for other envs the
success ratio, binned over env steps. Two panels: the paper's statistic (mean ± one standard
deviation of the best 3 of N seeds) and the honest one (the mean of all seeds with a 95%
bootstrap interval over seeds).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sarl_cli.envs.registry import is_grid_maze
from sarl_cli.errors import SarlError

N_BINS = 40
BEST_OF = 3


@dataclass(frozen=True)
class RunGroup:
    """One run folder (one algo + representation): a curve per seed on a shared grid."""

    name: str
    env_id: str
    steps: np.ndarray  # (bins,) bin centres in env steps
    curves: np.ndarray  # (seeds, bins)
    lower_is_better: bool
    ylabel: str


def _read_jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def seed_folders(folder: Path) -> list[Path]:
    seeds = sorted(p for p in Path(folder).glob("seed-*") if (p / "episodes.jsonl").exists())
    if not seeds:
        raise SarlError(f"{folder} holds no seed-*/episodes.jsonl (run `sarl fit-policy` first)")
    return seeds


def binned(end_steps: np.ndarray, values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mean of ``values`` of episodes ending in each bin; empty bins repeat the previous one
    (NaN before the first episode ends)."""
    which = np.clip(np.digitize(end_steps, edges) - 1, 0, len(edges) - 2)
    out = np.full(len(edges) - 1, np.nan)
    for b in np.unique(which):
        out[b] = values[which == b].mean()
    for b in range(1, len(out)):
        if np.isnan(out[b]):
            out[b] = out[b - 1]
    return out


def load_group(folder: Path) -> RunGroup:
    seeds = seed_folders(folder)
    meta = json.loads((seeds[0] / "checkpoint.pt.json").read_text())
    grid = is_grid_maze(meta["env_id"])
    total = int(meta["config"]["steps"])
    edges = np.linspace(0, total, N_BINS + 1)
    curves = []
    for seed in seeds:
        episodes = _read_jsonl(seed / "episodes.jsonl")
        if not episodes:
            raise SarlError(f"{seed} has no finished episode yet")
        end = np.array([e["env_step"] for e in episodes])
        value = np.array([e["length"] if grid else float(e["success"]) for e in episodes])
        curves.append(binned(end, value, edges))
    ylabel = "steps per episode" if grid else "success ratio"
    centres = (edges[:-1] + edges[1:]) / 2
    return RunGroup(Path(folder).name, meta["env_id"], centres, np.array(curves), grid, ylabel)


def best_of(group: RunGroup, k: int = BEST_OF) -> np.ndarray:
    """The k seeds with the best mean over the whole curve (the paper's protocol)."""
    score = np.nanmean(group.curves, axis=1)  # bins before a seed's first episode are NaN
    order = np.argsort(score if group.lower_is_better else -score)
    return group.curves[order[:k]]


def bootstrap_interval(curves: np.ndarray, n: int = 2000, seed: int = 0):
    """95% bootstrap interval of the mean over seeds, per bin."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(len(curves), size=(n, len(curves)))
    means = curves[picks].mean(axis=1)
    return np.percentile(means, 2.5, axis=0), np.percentile(means, 97.5, axis=0)


def curves_figure(groups: list[RunGroup]):
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for colour, group in zip(
        plt.rcParams["axes.prop_cycle"].by_key()["color"], groups, strict=False
    ):
        best = best_of(group)
        mean, std = best.mean(axis=0), best.std(axis=0)
        left.plot(group.steps, mean, color=colour, label=group.name)
        left.fill_between(group.steps, mean - std, mean + std, color=colour, alpha=0.25)
        low, high = bootstrap_interval(group.curves)
        right.plot(
            group.steps,
            group.curves.mean(axis=0),
            color=colour,
            label=f"{group.name} (n={len(group.curves)})",
        )
        right.fill_between(group.steps, low, high, color=colour, alpha=0.25)
    left.set_title(f"best {BEST_OF} seeds: mean ± std (paper)", fontsize=10)
    right.set_title("all seeds: mean, 95% bootstrap CI", fontsize=10)
    for ax in (left, right):
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    left.set_ylabel(groups[0].ylabel)
    fig.suptitle(groups[0].env_id, fontsize=11)
    fig.tight_layout()
    return fig


def newest_env_groups(root: Path) -> list[Path]:
    """The run folders of the env whose runs changed last."""
    folders = [p for p in Path(root).iterdir() if p.is_dir()] if Path(root).exists() else []
    folders = [p for p in folders if list(p.glob("seed-*/episodes.jsonl"))]
    if not folders:
        raise SarlError(f"no policy runs in {root} (run `sarl fit-policy` first)")

    def env_of(p: Path) -> str:
        return json.loads(next(p.glob("seed-*/checkpoint.pt.json")).read_text())["env_id"]

    def changed(p: Path) -> float:
        return max(f.stat().st_mtime for f in p.glob("seed-*/episodes.jsonl"))

    newest_env = env_of(max(folders, key=changed))
    return sorted(p for p in folders if env_of(p) == newest_env)
