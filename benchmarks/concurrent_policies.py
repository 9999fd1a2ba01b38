"""Env steps/s of the whole machine when policy groups share it, by worker processes each.

``sarl reproduce --jobs 2`` runs two chains at once, and each chain's policy group runs as
``sarl fit-policy --workers N``: on 2 cores two groups of two workers are four processes, each
stepping its env and its seeds' networks. This runs the real command (one process per group,
its seeds split over ``N`` worker processes) four ways, in rounds that alternate them: one
group alone and two side by side, each with ``--workers 2`` and ``--workers 1`` (all of a
group's seeds batched in one process). Random-action start steps are cut to
``--start-steps`` so that the time is mostly training.

It prints each way's median wall seconds (from the start of its commands to the end of the
last: process start, training and one short evaluation), its ratio to one group alone at
``--workers 2``, and the machine's env steps per second over all its groups.

    python benchmarks/concurrent_policies.py --steps 3000 --rounds 2
    python benchmarks/concurrent_policies.py --algo dqn --env robot8 --seeds 3
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import cpu_times, describe  # beside this script

from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env


def sarl(*args: str) -> list[str]:
    return [sys.executable, "-m", "sarl_cli", *args]


def run_groups(representation: Path, out: Path, count: int, workers: int, args) -> float:
    """Wall seconds of ``count`` policy groups started together, ``workers`` processes each."""
    command = sarl("fit-policy", "--algo", args.algo, "--repr", str(representation),
                   "--seeds", str(args.seeds), "--steps", str(args.steps),
                   "--eval-every", str(args.steps), "--set", "eval_episodes=1",
                   "--set", f"start_steps={args.start_steps}",
                   "--workers", str(workers), "--device", "cpu", "--quiet", "--force")  # fmt: skip
    started = time.perf_counter()
    procs = [
        subprocess.Popen([*command, "--out", str(out / f"group-{k}")], stdout=subprocess.DEVNULL)
        for k in range(count)
    ]
    if any(p.wait() != 0 for p in procs):
        raise SystemExit("a policy group failed")
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="robot3", help="a preset (its dataset is collected)")
    parser.add_argument("--algo", default="td3")
    parser.add_argument("--seeds", type=int, default=2, help="policy seeds per group")
    parser.add_argument("--steps", type=int, default=3000, help="env steps per seed")
    parser.add_argument("--start-steps", type=int, default=200, help="random-action steps")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    ways = {
        "alone, --workers 2": (1, 2),
        "alone, --workers 1": (1, 1),
        "2 at once, --workers 2": (2, 2),
        "2 at once, --workers 1": (2, 1),
    }
    seconds: dict[str, list[float]] = {way: [] for way in ways}
    with tempfile.TemporaryDirectory() as tmp:
        data, representation = Path(tmp) / "data.zarr", Path(tmp) / "sarl.pt"
        collect(resolve_env(args.env, {}), CollectConfig(1000, seed=0), data)
        subprocess.run(
            sarl(
                "fit-repr",
                "--data",
                str(data),
                "--epochs",
                "1",
                "--device",
                "cpu",
                "--quiet",
                "--out",
                str(representation),
            ),  # fmt: skip
            check=True,
            stdout=subprocess.DEVNULL,
        )
        started = cpu_times()
        for _ in range(args.rounds):
            for way, (count, workers) in ways.items():
                seconds[way].append(run_groups(representation, Path(tmp), count, workers, args))
    print(f"{args.env}, {args.algo}, {args.seeds} seeds x {args.steps} env steps per group "
          f"({args.start_steps} random), {args.rounds} rounds")  # fmt: skip
    base = statistics.median(seconds["alone, --workers 2"])
    print(f"{'way':26s} {'wall s':>7s} {'vs alone':>9s} {'env steps/s':>12s}")
    for way, (count, _) in ways.items():
        median = statistics.median(seconds[way])
        rate = count * args.seeds * args.steps / median
        print(f"{way:26s} {median:7.1f} {median / base:8.2f}x {rate:12.1f}")
    print(describe(started))


if __name__ == "__main__":
    main()
