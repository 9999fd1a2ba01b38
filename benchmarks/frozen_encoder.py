"""Robot env steps/s through a frozen encoder, as a `sarl fit-policy` worker sees its envs:
fp32 against bf16, eager against torch.compile, at one frame per call and at one frame per
seed of a batched group.

Each step is a pybullet step of every env, their 48x48 camera frames and φ_e of those frames
in one call (the robot's frames never repeat, so the latent cache misses every time), on one
torch thread like a policy worker. The encoder is the Representation API's (what
``load_representation(path, device, precision=...)`` gives fit-policy), whose linear layers
are row-independent so a frame's latent never depends on the frames beside it. Ways, timed side by
side in one run, interleaved over ``--repeats``:

- ``fp32`` and ``bf16`` (φ_e's weights held in bf16, under bf16 autocast): the two precisions
  ``fit-policy --precision`` offers (``auto`` is fp32, from this benchmark);
- each also through ``torch.compile`` of φ_e (dynamic shapes: the number of frames a call
  misses varies), which fit-policy does not offer: its compile time is printed beside it;
- at 1 env (``--seeds 1``, a seed alone) and at ``--seeds`` envs per call (a group of seeds in
  the batched engine).

Prints, per way, the median env steps/s (summed over the envs) and ms per encoded frame over
``--repeats`` runs of ``--steps`` uniformly random steps, and each one's ratio to fp32 eager
at the same number of envs. The encoder is the paper's architecture at a seeded
initialisation: its cost does not depend on its weights.

    python benchmarks/frozen_encoder.py --steps 300 --repeats 3 --seeds 10
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
import torch
from machine import cpu_times, describe  # noqa: E402  (beside this script)

import sarl_cli  # noqa: F401  (registers the envs)
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.api import Representation
from sarl_cli.repr.latent_cache import LatentCache
from sarl_cli.repr.train import build_model

ENV_ID = "sarl/Robot3-v0"
#: (label, precision, compiled)
WAYS = (
    ("fp32", "fp32", False),
    ("bf16", "bf16", False),
    ("fp32 compiled", "fp32", True),
    ("bf16 compiled", "bf16", True),
)


def encoder(precision: str, compiled: bool) -> tuple[Representation, float]:
    """A fresh frozen sarl encoder in ``precision``, and its compile time (0 if eager): the
    first call of each batch size compiles, so both sizes are warmed up here."""
    torch.manual_seed(0)
    model = build_model(ReprConfig(method="sarl"), (48, 48, 3), 3, "cpu")
    rep = Representation(model, {"env_id": ENV_ID}, precision)
    if not compiled:
        return rep, 0.0
    rep.model.encoder = torch.compile(rep.model.encoder, dynamic=True)
    start = time.perf_counter()
    for size in (1, 2):  # a dynamic graph once sizes differ; 0/1 specialise apart
        rep.encode(np.zeros((size, 48, 48, 3), np.uint8))
    return rep, time.perf_counter() - start


def run(rep: Representation, envs: int, steps: int) -> tuple[float, float]:
    """(env steps/s over all envs, ms per encoded frame) of ``steps`` random steps of each of
    ``envs`` robot envs, their frames encoded in one call per step."""
    cache = LatentCache(rep)
    group = [gym.make(ENV_ID) for _ in range(envs)]
    for seed, env in enumerate(group):
        env.action_space.seed(seed)
        env.reset(seed=seed)
    encode_seconds = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        frames = []
        for env in group:
            obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                obs, _ = env.reset()
            frames.append(obs)
        tic = time.perf_counter()
        cache.encode(np.stack(frames))
        encode_seconds += time.perf_counter() - tic
    seconds = time.perf_counter() - start
    for env in group:
        env.close()
    return envs * steps / seconds, 1e3 * encode_seconds / max(cache.misses, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="steps of each env per run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=10, help="envs per call in the group runs")
    parser.add_argument("--no-compile", action="store_true")
    args = parser.parse_args()
    started = cpu_times()
    torch.set_num_threads(1)
    ways = [w for w in WAYS if not (args.no_compile and w[2])]
    reps, compile_s = {}, {}
    for label, precision, compiled in ways:
        reps[label], compile_s[label] = encoder(precision, compiled)
    sizes = sorted({1, args.seeds})
    results = {(label, n): [] for label, *_ in ways for n in sizes}
    for _ in range(args.repeats):  # interleaved, so load drifts hit every way alike
        for n in sizes:
            for label, *_ in ways:
                results[label, n].append(run(reps[label], n, args.steps))
    print(f"{ENV_ID}, {args.steps} random steps x {args.repeats}, 1 torch thread (medians)")
    for n in sizes:
        base = statistics.median(r[0] for r in results["fp32", n])
        for label, *_ in ways:
            runs = results[label, n]
            rate = statistics.median(r[0] for r in runs)
            ms = statistics.median(r[1] for r in runs)
            spread = np.ptp([r[0] for r in runs])
            compiled = f"  compile {compile_s[label]:4.0f} s" if compile_s[label] else ""
            print(
                f"  {n:2d} env{'s' if n > 1 else ' '} {label:14s} {rate:7.1f} steps/s "
                f"(range {spread:5.1f})  {ms:6.2f} ms/frame  x{rate / base:.2f}{compiled}"
            )
    print(describe(started))


if __name__ == "__main__":
    main()
