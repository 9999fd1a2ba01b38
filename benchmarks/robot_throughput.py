"""Single-process throughput of the pybullet robot with its 48x48 camera (target: >= 1,000
env steps/s).

Three figures, each the median over ``--repeats`` runs of ``--steps`` uniformly random steps:

- ``gymnasium``: ``gymnasium.make("sarl/Robot8-v0")`` stepped one transition at a time,
  resets included, as any gymnasium client would;
- ``sarl collect``: the full ``collect`` stage into a zarr store (batched robots, compression,
  fingerprint), in transitions/s;
- ``camera only``: the 48x48 TinyRenderer frame alone, to show where the time goes.

    python benchmarks/robot_throughput.py --steps 5000 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from machine import cpu_times, describe  # noqa: E402  (beside this script)

import sarl_cli  # noqa: F401  (registers the envs)
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env


def random_steps_per_second(env: gym.Env, steps: int) -> float:
    """``steps`` uniformly random steps of ``env`` (seeded, resets included), per second; closes
    the env."""
    env.action_space.seed(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    seconds = time.perf_counter() - start
    env.close()
    return steps / seconds


def gym_loop(env_id: str, steps: int) -> float:
    return random_steps_per_second(gym.make(env_id), steps)


def collect_stage(preset: str, steps: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        collect(
            resolve_env(preset),
            CollectConfig(n_samples=steps, seed=0, n_envs=8),
            Path(tmp) / "r.zarr",
        )
        return steps / (time.perf_counter() - start)


def camera_only(env_id: str, steps: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    headings = np.linspace(-np.pi, np.pi, steps)
    start = time.perf_counter()
    for heading in headings:
        env.unwrapped.place(0.0, 0.0, float(heading))
    seconds = time.perf_counter() - start
    env.close()
    return steps / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--env", default="robot8", choices=["robot3", "robot8"])
    args = parser.parse_args()
    started = cpu_times()
    env_id = resolve_env(args.env).env_id
    rows = {
        "gymnasium env.step": lambda: gym_loop(env_id, args.steps),
        "sarl collect (to zarr)": lambda: collect_stage(args.env, args.steps),
        "camera only": lambda: camera_only(env_id, args.steps),
    }
    print(f"{args.env}, {args.steps} steps, median of {args.repeats} runs, one process")
    for name, run in rows.items():
        rates = [run() for _ in range(args.repeats)]
        spread = f"[{min(rates):,.0f}-{max(rates):,.0f}]"
        print(f"  {name:24s} {statistics.median(rates):8,.0f} steps/s  {spread}")
    print(describe(started))


if __name__ == "__main__":
    main()
