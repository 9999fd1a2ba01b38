"""The policy table of any run folders, of any env, as the reproduction's reports table them
(the mean return stands in for success where the env reports none):

    python examples/results_report.py runs/policy/Acrobot-v1-dqn-oracle runs/policy/...

A scale's whole report is ``sarl reproduce --scale S --report-only``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sarl_cli.experiments.report_tables import run_folder_rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="policy run folders")
    print("\n".join(run_folder_rows(parser.parse_args(argv).runs)))


if __name__ == "__main__":
    main()
