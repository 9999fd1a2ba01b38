"""Each method's default ``sarl fit-repr`` against the paper's 100 epochs, on one dataset.

For every learned method it runs ``sarl fit-repr --method M`` as a user types it (the method's
own early stopping) and ``--patience 0`` (all ``--epochs``, the paper's schedule), each in a
fresh process on the same dataset and seed, and prints the epochs each ran, the best epoch,
the held-out probe R², Hits@1 and total loss, the wall time and the probe R² gap. A method
whose default already runs every epoch (patience 0) is run once and shown in both columns.
It ends with the CPU and the load, and the held-out loss of every epoch of each 100-epoch run
goes to ``--curves`` (JSON), the curves the defaults are chosen on.

    python benchmarks/early_stopping.py --data datasets/maze6.zarr
    sarl collect --env maze6 --out datasets/maze6.zarr  # the quickstart's 5,000 transitions
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import cpu_times, describe  # noqa: E402  (beside this script)

from sarl_cli.checkpoint import load_checkpoint
from sarl_cli.methods import ReprConfig
from sarl_cli.repr_config import LEARNED_METHODS


def fit(data: Path, method: str, out: Path, extra: list[str]) -> tuple[dict, float]:
    """The checkpoint metadata and wall seconds of one ``sarl fit-repr`` process."""
    command = [sys.executable, "-m", "sarl_cli", "fit-repr", "--data", str(data)]
    command += ["--method", method, "--out", str(out), "--quiet", *extra]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode:
        raise SystemExit(f"fit-repr --method {method} failed:\n{done.stderr[-2000:]}")
    return load_checkpoint(out, "representation")[0], seconds


def row(meta: dict, seconds: float) -> dict:
    metrics = meta["metrics"]
    return {
        "epochs": meta["epochs_run"],
        "best": meta["best_epoch"],
        "probe_r2": metrics.get("probe_r2", float("nan")),
        "hits_at_1": metrics.get("hits_at_1", float("nan")),
        "loss": metrics.get("loss_total", float("nan")),
        "seconds": seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a dataset store")
    parser.add_argument("--epochs", type=int, default=100, help="the paper's schedule")
    parser.add_argument("--methods", nargs="+", default=list(LEARNED_METHODS))
    parser.add_argument("--curves", type=Path, help="write each full run's held-out losses")
    args = parser.parse_args()
    since = cpu_times()
    print(f"{args.data}: default fit-repr against --patience 0 --epochs {args.epochs} (seed 0)")
    print(
        f"{'method':7s} {'patience':>8s} | {'epochs':>6s} {'best':>4s} {'R²':>6s} {'Hits@1':>6s} "
        f"{'loss':>7s} {'time':>6s} | {'epochs':>6s} {'R²':>6s} {'Hits@1':>6s} {'loss':>7s} "
        f"{'time':>6s} | {'ΔR²':>6s}"
    )
    curves = {}
    with tempfile.TemporaryDirectory() as tmp:
        for method in args.methods:
            patience = ReprConfig(method=method).patience
            full_meta, full_s = fit(
                args.data, method, Path(tmp) / f"{method}-full.pt",
                ["--patience", "0", "--epochs", str(args.epochs)],
            )  # fmt: skip
            full = row(full_meta, full_s)
            curves[method] = [h["held_out_total"] for h in full_meta["history"]]
            default = full
            if patience:
                default_meta, default_s = fit(
                    args.data, method, Path(tmp) / f"{method}.pt", ["--epochs", str(args.epochs)]
                )
                default = row(default_meta, default_s)
            print(
                f"{method:7s} {patience:8d} | {default['epochs']:6d} {default['best']:4d} "
                f"{default['probe_r2']:6.3f} {default['hits_at_1']:6.3f} {default['loss']:7.4f} "
                f"{default['seconds']:5.0f}s | {full['epochs']:6d} {full['probe_r2']:6.3f} "
                f"{full['hits_at_1']:6.3f} {full['loss']:7.4f} {full['seconds']:5.0f}s | "
                f"{default['probe_r2'] - full['probe_r2']:+6.3f}",
                flush=True,
            )
    if args.curves:
        args.curves.write_text(json.dumps(curves, indent=1))
    print(describe(since))


if __name__ == "__main__":
    main()
