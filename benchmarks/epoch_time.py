"""Seconds per ``fit-repr`` epoch of ``jsae`` and ``jsae-c`` against ``sarl``, on the same data.

Issue #12's target for JSAE's pixel decoder: 100 epochs of ``jsae``/``jsae-c`` on the default
20k-transition maze6 dataset in at most 2× the time of ``sarl``. This trains each method with
``train_representation`` (what ``sarl fit-repr`` runs: every training step plus the held-out
evaluation after each epoch) for ``--epochs`` epochs, in ``--rounds`` rounds that alternate
the methods, so a load change on a shared machine hits all of them. It prints each method's
median seconds per epoch, the 100-epoch projection, and the median over rounds of its
epoch-time ratio to ``sarl`` in the same round.

    python benchmarks/epoch_time.py --epochs 2 --rounds 2
    python benchmarks/epoch_time.py --data datasets/maze6.zarr --bf16
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch
from machine import conditions, cpu_times  # noqa: E402  (beside this script)

from sarl_cli.data import load_dataset
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.train import train_representation

METHODS = ("sarl", "jsae", "jsae-c")


def epoch_seconds(dataset, method: str, epochs: int, bf16: bool) -> list[float]:
    """Wall-clock seconds of each of ``epochs`` epochs of ``method`` (patience 0)."""
    config = ReprConfig(method=method, epochs=epochs, patience=0, bf16=bf16)
    stamps = []
    train_representation(
        dataset,
        config,
        torch.device("cpu"),
        on_start=lambda steps: stamps.append(time.perf_counter()),
        on_epoch=lambda epoch, means: stamps.append(time.perf_counter()),
    )
    return [b - a for a, b in zip(stamps, stamps[1:], strict=False)]


def median_epoch(dataset, method: str, args: argparse.Namespace) -> float:
    """Median seconds per epoch of one ``method`` run of ``args.epochs`` epochs."""
    return statistics.median(epoch_seconds(dataset, method, args.epochs, args.bf16))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, help="a maze6 store (default: collect 20k)")
    parser.add_argument("--transitions", type=int, help="default: maze6's preset (20k)")
    parser.add_argument("--epochs", type=int, default=2, help="epochs per method per round")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--bf16", action="store_true")
    args = parser.parse_args()
    started = cpu_times()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.data
        if path is None:
            path, env = Path(tmp) / "maze6.zarr", resolve_env("maze6", {})
            size = args.transitions or env.preset.default_samples
            collect(env, CollectConfig(size, seed=0), path)
        dataset = load_dataset(path)
        per_round = [
            {m: median_epoch(dataset, m, args) for m in METHODS} for _ in range(args.rounds)
        ]
    print(
        f"maze6, {dataset.meta['n_transitions']} transitions, {args.epochs} epochs x "
        f"{args.rounds} rounds, {'bf16' if args.bf16 else 'fp32'}, "
        f"{torch.get_num_threads()} threads, {conditions(started)}"
    )
    print(f"{'method':8s} {'s/epoch':>8s} {'range':>13s} {'100 epochs':>11s} {'vs sarl':>8s}")
    for method in METHODS:
        seconds = [r[method] for r in per_round]
        ratio = statistics.median(r[method] / r["sarl"] for r in per_round)
        median = statistics.median(seconds)
        print(
            f"{method:8s} {median:8.1f} {min(seconds):6.1f}-{max(seconds):<6.1f} "
            f"{100 * median / 60:7.1f} min {ratio:7.2f}x"
        )


if __name__ == "__main__":
    main()
