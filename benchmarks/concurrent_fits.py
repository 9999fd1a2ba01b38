"""Seconds per ``fit-repr`` epoch when two fits share the machine, by torch threads per fit.

``sarl reproduce --jobs 2`` runs two chains at once, and a fit's torch threads default to
every core: on 2 cores two fits run 4 threads, and each parallel region waits at its barrier
for a thread the other fit has descheduled. This runs the real command (``sarl fit-repr``, as
the reproduction runs it, one process per fit) three ways, in rounds that alternate them:

- ``alone``: one fit with torch's default threads (the baseline);
- ``2 at once, default threads``: two fits side by side, each with torch's default;
- ``2 at once, --threads N``: two fits side by side with N = cores / 2 each (what
  ``reproduce --jobs 2`` passes).

It prints each way's median seconds per epoch of one fit (the checkpoint's ``train_seconds``
over its epochs: every training step, the held-out evaluation, and the data's preparation
once, a fixed cost that a short fit spreads over fewer epochs), its ratio to ``alone``, and
the machine's throughput in fit epochs per minute.

    python benchmarks/concurrent_fits.py --epochs 2 --rounds 2
    python benchmarks/concurrent_fits.py --data datasets/robot3.zarr --method mdp-h
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from machine import cpu_times, describe  # noqa: E402  (beside this script)

from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.experiments.driver import threads_per_fit


def run_fits(data: Path, out: Path, count: int, threads: int | None, args) -> list[float]:
    """Seconds per epoch of each of ``count`` fits started together (``threads`` torch
    threads each; None: torch's default)."""
    command = [sys.executable, "-m", "sarl_cli", "fit-repr", "--method", args.method,
               "--data", str(data), "--epochs", str(args.epochs), "--patience", "0",
               "--precision", "fp32", "--device", "cpu", "--quiet", "--force"]  # fmt: skip
    command += [] if threads is None else ["--threads", str(threads)]
    paths = [out / f"fit-{k}.pt" for k in range(count)]
    procs = [
        subprocess.Popen([*command, "--seed", str(k), "--out", str(path)])
        for k, path in enumerate(paths)
    ]
    if any(p.wait() != 0 for p in procs):
        raise SystemExit("a fit failed")
    seconds = []
    for path in paths:
        meta = json.loads(path.with_name(path.name + ".json").read_text())
        seconds.append(meta["train_seconds"] / meta["epochs_run"])
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, help="a dataset store (default: collect robot3)")
    parser.add_argument("--transitions", type=int, default=2000, help="collected by default")
    parser.add_argument("--method", default="sarl")
    parser.add_argument("--epochs", type=int, default=2, help="epochs per fit")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    split = threads_per_fit(2, "local")  # what `reproduce --jobs 2` passes each fit
    ways = {
        "alone": (1, None),
        "2 at once, default threads": (2, None),
        f"2 at once, --threads {split}": (2, split),
    }
    started = cpu_times()
    seconds: dict[str, list[float]] = {way: [] for way in ways}
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if data is None:
            data = Path(tmp) / "robot3.zarr"
            collect(resolve_env("robot3", {}), CollectConfig(args.transitions, seed=0), data)
        for _ in range(args.rounds):
            for way, (count, threads) in ways.items():
                seconds[way].append(
                    statistics.median(run_fits(data, Path(tmp), count, threads, args))
                )
    print(f"{data.name}, {args.method}, {args.epochs} epochs per fit x {args.rounds} rounds, fp32")
    base = statistics.median(seconds["alone"])
    print(f"{'way':32s} {'s/epoch':>8s} {'vs alone':>9s} {'epochs/min':>11s}")
    for way, (count, _) in ways.items():
        median = statistics.median(seconds[way])
        print(f"{way:32s} {median:8.1f} {median / base:8.2f}x {60 * count / median:11.2f}")
    print(describe(started))


if __name__ == "__main__":
    main()
