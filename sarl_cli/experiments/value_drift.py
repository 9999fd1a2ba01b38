"""Does a DQN run's success fall because its values drift? Each evaluation's greedy success
beside the logged mean Q, over a run folder's seeds (``examples/value_drift.py`` prints it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sarl_cli.errors import UsageError
from sarl_cli.experiments.stats import seed_evals


def drift_lines(folder: Path, bound: float | None) -> list[str]:
    """The table of one run folder: success and mean Q by evaluation, then per seed."""
    runs = [evals for evals in seed_evals(folder) if evals]
    if not runs or any("q_mean" not in e for evals in runs for e in evals):
        raise UsageError(f"{folder} has no DQN evaluations with a mean Q to read")
    steps = min(len(evals) for evals in runs)
    success = np.array([[e["success_rate"] for e in evals[:steps]] for evals in runs])
    q_mean = np.array([[e["q_mean"] for e in evals[:steps]] for evals in runs])
    lines = [
        f"{folder.name} ({len(runs)} seeds)",
        "| env step | greedy success | mean Q | largest seed's mean Q |",
        "|---|---|---|---|",
    ]
    for k in range(steps):
        lines.append(
            f"| {runs[0][k]['env_step']} | {success[:, k].mean():.2f} | "
            f"{q_mean[:, k].mean():.2f} | {q_mean[:, k].max():.2f} |"
        )
    final_q, final_success = q_mean[:, -1], success[:, -1]
    pairs = ", ".join(f"{q:.2f}/{s:.1f}" for q, s in zip(final_q, final_success, strict=True))
    lines.append(f"final mean Q / success per seed: {pairs}")
    if np.ptp(final_q) > 0 and np.ptp(final_success) > 0:
        lines.append(f"correlation over seeds: {np.corrcoef(final_q, final_success)[0, 1]:+.2f}")
    if bound is not None:
        above = final_q > bound
        lines.append(f"seeds whose final mean Q exceeds the bound {bound:g}: {int(above.sum())}")
    return lines
