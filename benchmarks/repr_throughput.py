"""Training throughput of ``sarl fit-repr`` on maze6: naive per-sample encoding against sarl's.

In one run, on the same data and model, it times full training steps (forward, backward, Adam)
of the ``sarl`` method for:

- naive: every transition's obs and next_obs encoded (2 × batch frames per step), with
  torch's default Adam;
- dedup with the default Adam: each distinct frame of the batch encoded once (exact);
- dedup fp32 with fused Adam: sarl's default path;
- dedup + bf16 autocast (opt-in ``--bf16``);
- dedup without channels_last (NCHW-contiguous input), to show what the layout buys;

and prints steps/s, the ratio to naive, the projected time of 100 epochs on a 20k-transition
dataset, and the encoder's achieved GFLOP/s next to a measured matmul GFLOP/s.

    python benchmarks/repr_throughput.py --steps 8
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from machine import cpu_times, describe  # noqa: E402  (beside this script)

from sarl_cli.data import load_dataset
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.batching import TrainingData, make_batch
from sarl_cli.repr.train import build_model
from sarl_cli.torch_utils import autocast


def encoder_gflop(obs_shape=(50, 50, 3), latent_dim=10) -> float:
    """Forward GFLOP of the paper's encoder for one frame (multiply-add = 2 FLOP)."""
    h, w, c = obs_shape
    conv1 = (h - 2) * (w - 2) * 32 * c * 9 * 2
    conv2 = (h - 6) * (w - 6) * 64 * 32 * 25 * 2
    flat = 64 * (h - 6) * (w - 6)
    fc = (flat * 64 + 64 * 32 + 32 * latent_dim) * 2
    return (conv1 + conv2 + fc) / 1e9


def matmul_gflops(dtype: torch.dtype, n: int = 2048, reps: int = 8) -> float:
    a = torch.rand(n, n).to(dtype)
    a @ a
    start = time.perf_counter()
    for _ in range(reps):
        a @ a
    return reps * 2 * n**3 / (time.perf_counter() - start) / 1e9


def time_steps(
    data, idx_batches, dedup: bool, bf16: bool, channels_last: bool, fused: bool
) -> tuple[float, float]:
    """Median seconds per training step and mean frames encoded per step."""
    torch.manual_seed(0)
    config = ReprConfig(method="sarl")
    model = build_model(config, (50, 50, 3), 4, torch.device("cpu"))
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, fused=fused)
    generator = torch.Generator().manual_seed(0)
    times, frames = [], []
    for k, idx in enumerate(idx_batches):
        start = time.perf_counter()
        batch = make_batch(data, idx, generator, dedup)
        if not channels_last:
            batch.frames = batch.frames.contiguous()
            model.encoder.convs.to(memory_format=torch.contiguous_format)
        with autocast(torch.device("cpu"), bf16):
            losses = model.losses(batch)
        optimizer.zero_grad()
        losses["total"].backward()
        optimizer.step()
        if k:  # the first step warms up kernels
            times.append(time.perf_counter() - start)
            frames.append(len(batch.frames))
    return statistics.median(times), float(np.mean(frames))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8, help="timed steps per variant")
    parser.add_argument("--naive-steps", type=int, default=3, help="timed naive steps (slow)")
    parser.add_argument("--batch-size", type=int, default=256)
    args = parser.parse_args()
    started = cpu_times()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "maze6.zarr"
        collect(resolve_env("maze6"), CollectConfig(5000, seed=0), path)
        dataset = load_dataset(path)
    data = TrainingData.build(dataset, 0.1, seed=0, device=torch.device("cpu"))
    rng = np.random.default_rng(0)

    def batches(n):
        return [rng.choice(data.train, args.batch_size, replace=False) for _ in range(n + 1)]

    # naive: every transition's frames, torch's default (per-tensor) Adam; sarl: dedup + fused
    variants = {
        "naive (per sample)": (False, False, True, False, args.naive_steps),
        "dedup, default Adam": (True, False, True, False, args.steps),
        "dedup fp32 (sarl)": (True, False, True, True, args.steps),
        "dedup bf16 (--bf16)": (True, True, True, True, args.steps),
        "dedup fp32 NCHW": (True, False, False, True, args.steps),
    }
    results = {}
    for name, (dedup, bf16, channels_last, fused, n) in variants.items():
        results[name] = time_steps(data, batches(n), dedup, bf16, channels_last, fused)
    steps_100_epochs = 100 * -(-18_000 // args.batch_size)  # 20k transitions, 10% held out
    gflop = encoder_gflop()
    fp32, bf16 = matmul_gflops(torch.float32), matmul_gflops(torch.bfloat16)
    naive = results["naive (per sample)"][0]
    print(f"sarl method, maze6, batch {args.batch_size}, {torch.get_num_threads()} threads")
    print(
        f"matmul: fp32 {fp32:.0f} GFLOP/s, bf16 {bf16:.0f} GFLOP/s; encoder {gflop:.3f} GFLOP/frame"
    )
    print(
        f"{'variant':20s} {'frames':>7s} {'steps/s':>8s} {'vs naive':>9s} {'100 ep/20k':>11s} "
        f"{'enc GFLOP/s*':>12s}"
    )
    for name, (seconds, frames) in results.items():
        achieved = 3 * gflop * frames / seconds  # forward + backward ≈ 3 × forward
        print(
            f"{name:20s} {frames:7.0f} {1 / seconds:8.2f} {naive / seconds:8.1f}x "
            f"{steps_100_epochs * seconds / 60:9.1f} min {achieved:12.0f}"
        )
    print("* encoder FLOPs (forward + backward = 3x forward) over the whole training step's time")
    print(describe(started))


if __name__ == "__main__":
    main()
