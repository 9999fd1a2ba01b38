"""Throughput of ``sarl collect`` against a plain per-step gymnasium loop, both to zarr.

Both paths write the same fields with the same codec, chunking and zarr config into a zarr v3
store; the baseline steps ``gymnasium.make("sarl/Maze6-v0")`` one transition at a time. Prints
the median transitions/s of each over ``--repeats`` runs, their ratio, and the store size.

    python benchmarks/collect_throughput.py --samples 100000 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import zarr
from machine import cpu_times, describe  # noqa: E402  (beside this script)
from zarr.codecs import ZstdCodec

import sarl_cli  # noqa: F401  (registers the envs)
from sarl_cli.data.collect import CHUNK_ROWS, CollectConfig, collect
from sarl_cli.data.schema import field_layout
from sarl_cli.envs import resolve_env


def store_size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def run_sarl(samples: int, out: Path) -> float:
    start = time.perf_counter()
    collect(resolve_env("maze6"), CollectConfig(n_samples=samples, seed=0), out)
    return time.perf_counter() - start


def run_gym_loop(samples: int, out: Path) -> float:
    start = time.perf_counter()
    env = gym.make("sarl/Maze6-v0")
    rng = np.random.default_rng(0)
    rows = {name: [] for name in field_layout((50, 50, 3), 2)}
    obs, info = env.reset(seed=0)
    episode = 0
    for _ in range(samples):
        action = int(rng.integers(4))
        next_obs, reward, terminated, truncated, next_info = env.step(action)
        for name, value in (
            ("obs", obs),
            ("action", action),
            ("reward", reward),
            ("next_obs", next_obs),
            ("terminated", terminated),
            ("truncated", truncated),
            ("episode", episode),
            ("state", info["state"]),
            ("next_state", next_info["state"]),
        ):
            rows[name].append(value)
        obs, info = next_obs, next_info
        if terminated or truncated:
            obs, info = env.reset()
            episode += 1
    group = zarr.open_group(str(out), mode="w", zarr_format=3)
    for name, (dtype, shape) in field_layout((50, 50, 3), 2).items():
        data = np.asarray(rows[name], dtype=dtype)
        array = group.create_array(
            name,
            shape=data.shape,
            chunks=(CHUNK_ROWS, *shape),
            dtype=dtype,
            compressors=ZstdCodec(level=3),
            config={"write_empty_chunks": True},
        )
        array[:] = data
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    started = cpu_times()
    times = {"sarl collect": [], "gymnasium loop": []}
    sizes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for name, runner in (("sarl collect", run_sarl), ("gymnasium loop", run_gym_loop)):
                out = Path(tmp) / f"{name.replace(' ', '-')}-{r}.zarr"
                times[name].append(runner(args.samples, out))
                sizes[name] = store_size(out)
    print(f"maze6, {args.samples} transitions, median of {args.repeats} runs (incl. zarr write)")
    rates = {}
    for name, ts in times.items():
        rates[name] = args.samples / statistics.median(ts)
        print(
            f"  {name:15s} {rates[name]:10,.0f} transitions/s   store {sizes[name] / 1e6:6.1f} MB"
        )
    print(f"  ratio sarl/gym  {rates['sarl collect'] / rates['gymnasium loop']:10.1f}x")
    print(describe(started))


if __name__ == "__main__":
    main()
