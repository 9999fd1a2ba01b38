"""Seconds per ``fit-repr`` epoch of ``jsae`` and ``jsae-c`` against ``sarl``, on the same data.

Issue #12's target for JSAE's pixel decoder: 100 epochs of ``jsae``/``jsae-c`` on the default
20k-transition maze6 dataset in at most 2× the time of ``sarl``. This trains each method with
``train_representation`` (what ``sarl fit-repr`` runs: every training step plus the held-out
evaluation after each epoch) for ``--epochs`` epochs, in ``--rounds`` rounds that alternate
the methods, so a load change on a shared machine hits all of them. It prints each method's
median seconds per epoch, the 100-epoch projection, and the median over rounds of its
epoch-time ratio to ``sarl`` in the same round.

    python benchmarks/epoch_time.py --epochs 2 --rounds 2
    python benchmarks/epoch_time.py --data datasets/maze6.zarr --precision bf16
    python benchmarks/epoch_time.py --methods sarl --compile-too --epochs 2 --rounds 1
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch
from machine import cpu_times, describe  # noqa: E402  (beside this script)

from sarl_cli.data import load_dataset
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import ReprConfig
from sarl_cli.precision import PRECISIONS
from sarl_cli.repr.train import train_representation

METHODS = ("sarl", "jsae", "jsae-c")


def epoch_seconds(
    dataset, method: str, epochs: int, precision: str, compile: bool = False
) -> list[float]:
    """Wall-clock seconds of each of ``epochs`` epochs of ``method`` (patience 0); with
    ``compile`` the first epoch includes the compilation, as in ``fit-repr --compile``."""
    config = ReprConfig(method=method, epochs=epochs, patience=0, precision=precision)
    stamps = []
    train_representation(
        dataset,
        config,
        torch.device("cpu"),
        on_start=lambda steps: stamps.append(time.perf_counter()),
        on_epoch=lambda epoch, means: stamps.append(time.perf_counter()),
        compile=compile,
    )
    return [b - a for a, b in zip(stamps, stamps[1:], strict=False)]


def median_epoch(dataset, method: str, args: argparse.Namespace) -> float:
    """Median seconds per epoch of one ``method`` run of ``args.epochs`` epochs."""
    return statistics.median(epoch_seconds(dataset, method, args.epochs, args.precision))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, help="a dataset store (default: collect maze6)")
    parser.add_argument("--transitions", type=int, help="default: maze6's recipe (20k)")
    parser.add_argument("--epochs", type=int, default=2, help="epochs per method per round")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--precision", choices=PRECISIONS, default="fp32")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), help="first: the base")
    parser.add_argument(
        "--compile-too",
        action="store_true",
        help="also time each method compiled: its first epoch (compilation included) and "
        "the later ones",
    )
    args = parser.parse_args()
    started = cpu_times()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.data
        if path is None:
            path, env = Path(tmp) / "maze6.zarr", resolve_env("maze6", {})
            size = args.transitions or env.preset.recipe_samples
            collect(env, CollectConfig(size, seed=0), path)
        dataset = load_dataset(path)
        per_round, compiled = [], {m: [] for m in args.methods}
        for _ in range(args.rounds):
            per_round.append({m: median_epoch(dataset, m, args) for m in args.methods})
            for m in args.methods if args.compile_too else ():
                compiled[m].append(epoch_seconds(dataset, m, args.epochs, args.precision, True))
    print(
        f"{dataset.meta['env_id']}, {dataset.meta['n_transitions']} transitions, "
        f"{args.epochs} epochs x {args.rounds} rounds, {args.precision}"
    )
    print(f"{'method':8s} {'s/epoch':>8s} {'range':>13s} {'100 epochs':>11s} {'vs sarl':>8s}")
    for method in args.methods:
        seconds = [r[method] for r in per_round]
        ratio = statistics.median(r[method] / r[args.methods[0]] for r in per_round)
        median = statistics.median(seconds)
        print(
            f"{method:8s} {median:8.1f} {min(seconds):6.1f}-{max(seconds):<6.1f} "
            f"{100 * median / 60:7.1f} min {ratio:7.2f}x"
        )
    for method, runs in compiled.items():
        if runs:
            first = statistics.median(r[0] for r in runs)
            later = statistics.median(x for r in runs for x in r[1:]) if args.epochs > 1 else 0
            eager = statistics.median(r[method] for r in per_round)
            print(
                f"{method:8s} compiled: epoch 1 (compilation included) {first:.1f} s against "
                f"{eager:.1f} s eager; later epochs {later:.1f} s"
            )
    print(describe(started))


if __name__ == "__main__":
    main()
