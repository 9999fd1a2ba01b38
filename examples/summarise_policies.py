"""Summarise policy run folders: final greedy evaluation and steps to a near-optimal policy.

For each run folder (runs/policy/<env>-<algo>-<method>) prints, over its seeds, the mean and
range of the final success rate and excess steps over the shortest path, and the first env
step at which a seed's greedy evaluation succeeded from every start within 1 step of the
shortest path on average.

    python examples/summarise_policies.py runs/policy/maze6-td3-sarl runs/policy/maze6-dqn-mdp-h
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sarl_cli.policy.run_folder import EVALS, seed_folders


def seed_evals(folder: Path) -> list[list[dict]]:
    return [
        [json.loads(line) for line in (seed / EVALS).read_text().splitlines()]
        for seed in seed_folders(folder)
        if (seed / EVALS).exists()
    ]


def first_near_optimal(evals: list[dict], tolerance: float = 1.0) -> float:
    for record in evals:
        if record["success_rate"] == 1.0 and record.get("mean_excess_steps", 0.0) <= tolerance:
            return float(record["env_step"])
    return float("nan")


def describe(values: list[float]) -> str:
    finite = [v for v in values if np.isfinite(v)]
    if not finite:
        return "never"
    extra = f" ({len(values) - len(finite)} never)" if len(finite) < len(values) else ""
    return f"{np.mean(finite):.2f} [{min(finite):.2f}, {max(finite):.2f}]{extra}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    args = parser.parse_args()
    print("| run | seeds | final success | final excess steps | steps to near-optimal |")
    print("|---|---|---|---|---|")
    for folder in args.runs:
        runs = [evals for evals in seed_evals(folder) if evals]
        success = [evals[-1]["success_rate"] for evals in runs]
        excess = [evals[-1].get("mean_excess_steps", float("nan")) for evals in runs]
        reach = [first_near_optimal(evals) for evals in runs]
        print(
            f"| {folder.name} | {len(runs)} | {describe(success)} | {describe(excess)} | "
            f"{describe(reach)} |"
        )


if __name__ == "__main__":
    main()
