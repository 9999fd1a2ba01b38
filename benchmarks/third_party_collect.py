"""Collection rates of third-party envs: ``collect()`` at ``--n-envs 32`` and 1, beside the
wrapped env stepped alone with random actions and no store (the env's own cost).

The rows are the guide's (docs/guide/your-env.md, "Collection rate"): MiniGrid's empty 8x8
room drawn at 48x48 by its own wrappers (tile 6), and CartPole rendered and resized to 48x72.
Prints the median transitions/s of each over ``--repeats`` runs, the store included, after an
untimed warm-up collection that imports the env's package.

    python benchmarks/third_party_collect.py --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import cpu_times, describe  # noqa: E402  (beside this script)

import sarl_cli  # noqa: F401  (registers the envs)
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.envs.third_party import ObsSpec, WrapperSpec, make_env

#: name -> (env id, the frames' recipe, transitions per run)
ROWS = {
    "MiniGrid-Empty-8x8 at 48x48 (tile 6)": (
        "minigrid:MiniGrid-Empty-8x8-v0",
        ObsSpec(
            (
                WrapperSpec("minigrid.wrappers:RGBImgObsWrapper", {"tile_size": 6}),
                WrapperSpec("minigrid.wrappers:ImgObsWrapper"),
            )
        ),
        4000,
    ),
    "CartPole-v1 --pixels --obs-size 48x72": (
        "CartPole-v1",
        ObsSpec(pixels=True, obs_size=(48, 72)),
        2000,
    ),
}


def time_collect(env_id: str, obs: ObsSpec, samples: int, n_envs: int, out: Path) -> float:
    start = time.perf_counter()
    collect(resolve_env(env_id, obs=obs), CollectConfig(samples, seed=0, n_envs=n_envs), out)
    return time.perf_counter() - start


def time_env_alone(env_id: str, obs: ObsSpec, samples: int) -> float:
    """The wrapped env stepped ``samples`` times with seeded random actions, nothing kept."""
    start = time.perf_counter()
    env = make_env(env_id, {}, obs)
    env.action_space.seed(0)
    env.reset(seed=0)
    for _ in range(samples):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    env.close()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    started = cpu_times()
    columns = ("--n-envs 32", "--n-envs 1", "env alone, no store")
    print(f"transitions/s, median of {args.repeats} runs (collect: the zarr store included)")
    print(f"  {'env':40s} {'transitions':>11s} " + " ".join(f"{c:>20s}" for c in columns))
    with tempfile.TemporaryDirectory() as tmp:
        for row, (name, (env_id, obs, samples)) in enumerate(ROWS.items()):
            time_collect(env_id, obs, 64, 2, Path(tmp) / f"{row}-warm-up.zarr")  # imports
            times: dict[str, list[float]] = {c: [] for c in columns}
            for r in range(args.repeats):
                for n_envs in (32, 1):
                    out = Path(tmp) / f"{row}-{n_envs}-{r}.zarr"
                    seconds = time_collect(env_id, obs, samples, n_envs, out)
                    times[f"--n-envs {n_envs}"].append(seconds)
                times[columns[2]].append(time_env_alone(env_id, obs, samples))
            rates = [samples / statistics.median(times[c]) for c in columns]
            ranges = [np.ptp([samples / t for t in times[c]]) for c in columns]
            pairs = zip(rates, ranges, strict=True)
            cells = " ".join(f"{rate:8,.0f} (range {gap:4,.0f})" for rate, gap in pairs)
            print(f"  {name:40s} {samples:11,d} {cells}")
    print(describe(started))


if __name__ == "__main__":
    main()
