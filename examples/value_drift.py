"""Does a DQN run's success fall because its values drift? Greedy success beside mean Q.

For each run folder prints, at every evaluation, the mean over seeds of the greedy success and
of the logged mean Q (over the last updates' batches) and the largest seed's mean Q; then each
seed's final pair and their correlation over seeds. Where every reward but the terminal one is
at most 0, as on the robot (r_reached = 1), no Q-value can exceed the terminal reward: pass it
as ``--bound`` to count the seeds whose mean Q is above it.

    python examples/value_drift.py runs/reproduce-robot/runs/policy/robot8-dqn-oracle \
        runs/reproduce-robot/runs/policy/robot8-dqn-oracle-double-q --bound 1
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sarl_cli.experiments.stats import seed_evals


def drift_lines(folder: Path, bound: float | None) -> list[str]:
    """The table of one run folder: success and mean Q by evaluation, then per seed."""
    runs = [evals for evals in seed_evals(folder) if evals]
    if not runs or any("q_mean" not in e for evals in runs for e in evals):
        raise SystemExit(f"error: {folder} has no DQN evaluations with a mean Q to read")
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument(
        "--bound", type=float, default=None, help="the largest value any Q can truly have"
    )
    args = parser.parse_args()
    for folder in args.runs:
        print("\n".join(drift_lines(folder, args.bound)), end="\n\n")


if __name__ == "__main__":
    main()
