"""How far ``sarl reproduce``'s estimate model is from what the committed records measured.

For each CPU named in a scale's records it prints the factors the driver rescales the model by
(``cpu_history``: by task kind and env, the median over like tasks of recorded over modelled
wall time; by kind and env family, the median of those) and, with ``--rows``, every recorded
task (its commands in one record summed, as ``cpu_history`` sums them) beside the model's time
for it. The model's rates were measured on a 2-core AMD EPYC Zen 3 in fp32; a factor far from
1 on that CPU says that a rate in ``sarl_cli/experiments/estimates.py`` is due for a new
measurement.

    python benchmarks/estimates_against_records.py --scale robot --rows
    python benchmarks/estimates_against_records.py --scale decisive --scale robot
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from sarl_cli.experiments.chains import build_chains, runs_task
from sarl_cli.experiments.estimates import cpu_history, like_key, modelled_seconds, rated
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.records import RecordStore
from sarl_cli.experiments.scale import load_scale
from sarl_cli.experiments.tasks import Execution, build_tasks

RECORDS = Path(__file__).resolve().parents[1] / "examples" / "records"


def task_rows(experiment: Experiment, chains: list, records: list[dict], jobs: int) -> list[str]:
    """One line per recorded task: chain, like key, CPU, recorded and modelled seconds."""
    by_name = {c.name: c for c in chains}
    rows = []
    for record in records:
        chain = by_name.get(record["chain"])
        for task in chain.tasks if chain else ():
            mine = [c for c in record["commands"] if runs_task(experiment, task, c["command"])]
            if not mine:
                continue
            wall = sum(c["wall_s"] for c in mine)
            modelled = modelled_seconds(experiment, task, jobs)
            key = " ".join(map(str, like_key(experiment, task)))
            cpus = " and ".join(dict.fromkeys(c["cpu"] for c in mine))
            rows.append(
                f"  {record['chain']:<28} {key:<42} {wall:8.0f} {modelled:8.0f} "
                f"{wall / modelled:6.2f}" + ("" if rated(task) else "  (not rated)") + f"  [{cpus}]"
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scale", action="append", required=True, help="a scale (repeatable)")
    parser.add_argument("--jobs", type=int, default=2, help="chains at once (the model's slowdown)")
    parser.add_argument("--rows", action="store_true", help="print every recorded task too")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        for name in args.scale:
            experiment = Experiment(load_scale(name), Path(work), Path(work) / "figures")
            chains = build_chains(experiment, build_tasks(experiment, Execution()))
            records = list(RecordStore(RECORDS / name).chains())
            cpus = sorted({c["cpu"] for r in records for c in r["commands"]})
            print(f"{name}: {len(records)} recorded chains, model at --jobs {args.jobs}")
            for cpu in cpus:
                history = cpu_history(experiment, chains, records, cpu, args.jobs)
                print(f"  {cpu}: recorded/modelled")
                for level, factors in (("env", history.env_factors),
                                       ("family", history.family_factors)):  # fmt: skip
                    cells = ", ".join(f"{k} {w} {v:.2f}" for (k, w), v in sorted(factors.items()))
                    print(f"    by {level}: {cells or 'none rated'}")
            if args.rows:
                print(f"  {'chain':<28} {'like task':<42} {'recorded':>8} {'model':>8} ratio")
                print("\n".join(task_rows(experiment, chains, records, args.jobs)))


if __name__ == "__main__":
    main()
