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

from sarl_cli.errors import SarlError
from sarl_cli.experiments.value_drift import drift_lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument(
        "--bound", type=float, default=None, help="the largest value any Q can truly have"
    )
    args = parser.parse_args()
    try:
        for folder in args.runs:
            print("\n".join(drift_lines(folder, args.bound)), end="\n\n")
    except SarlError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main()
