"""Env steps/s of a gymnasium vector env seen through a representation: each env encoding its
own frame (``SyncVectorEnv`` of :func:`sarl_cli.make_env`) against one encoder call for all
envs a step (:func:`sarl_cli.make_vector_env`).

On a maze the latent cache answers almost every frame, so only the robot, whose frames never
repeat, shows the encoder's share. Each run steps both the same way (random latent actions,
the same seeds) and checks that their latents agree bit for bit. Prints steps/s, median of
the repeats, and the median of the paired ratios.

    python benchmarks/vector_latents.py --envs 4 16 --steps 200 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from machine import cpu_times, describe  # noqa: E402  (beside this script)

import sarl_cli
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.stage import fit_representation


def representation(env: str, folder: Path) -> Path:
    """A one-epoch sarl representation of ``env`` (its speed, not its quality, matters)."""
    collect(resolve_env(env), CollectConfig(n_samples=500, seed=0), folder / f"{env}.zarr")
    config = ReprConfig(method="sarl", epochs=1, patience=0)
    cpu = torch.device("cpu")
    return fit_representation(folder / f"{env}.zarr", config, cpu, folder / f"{env}.pt", False).path


def steps_per_second(env: gym.vector.VectorEnv, steps: int, dim: int) -> tuple[float, np.ndarray]:
    """Vector steps × envs per second over ``steps`` random latent-action steps, and the last
    latents (to compare the two ways)."""
    rng = np.random.default_rng(0)
    latents, _ = env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (env.num_envs, dim)).astype(np.float32)
        latents = env.step(actions)[0]
    return steps * env.num_envs / (time.perf_counter() - start), latents


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", nargs="+", default=["robot3", "maze6"])
    parser.add_argument("--envs", type=int, nargs="+", default=[4, 16], help="envs per vector")
    parser.add_argument("--steps", type=int, default=200, help="vector steps per run")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    started = cpu_times()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        for env_name in args.env:
            rep = sarl_cli.load_representation(representation(env_name, Path(tmp)))
            dim = rep.model.config.action_dim
            for n in args.envs:
                single, batched = [], []
                for _ in range(args.repeats):
                    one_by_one = gym.vector.SyncVectorEnv(
                        [lambda rep=rep: sarl_cli.make_env(rep, latent_actions=True)] * n
                    )
                    rate, last = steps_per_second(one_by_one, args.steps, dim)
                    single.append(rate)
                    together = sarl_cli.make_vector_env(rep, n, latent_actions=True)
                    rate, batched_last = steps_per_second(together, args.steps, dim)
                    batched.append(rate)
                    assert np.array_equal(last, batched_last), "the two ways' latents differ"
                    one_by_one.close()
                    together.close()
                ratio = statistics.median(b / s for b, s in zip(batched, single, strict=True))
                print(
                    f"{env_name}, {n} envs: one call per env {statistics.median(single):8.0f} "
                    f"steps/s, one call per step {statistics.median(batched):8.0f} steps/s, "
                    f"ratio {ratio:.2f} (median of {args.repeats}, 1 torch thread)"
                )
    print(describe(started))


if __name__ == "__main__":
    main()
