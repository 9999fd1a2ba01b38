"""Robot env steps/s through a frozen encoder, as a `sarl fit-policy` worker sees its env.

Each step is a pybullet step, its 48x48 camera frame and φ_e of that frame at batch 1 (the
robot's frames never repeat, so the latent cache misses every time), on one torch thread like
a policy worker. Three ways of encoding, timed side by side in one run:

- ``fp32, weight permuted per call``: the encoder before issue #12, whose first FC weight
  (7.2M weights) was stored C-major and permuted to the channels_last map's (H, W, C) order
  on every call;
- ``fp32, weight (H,W,C)-major``: today's encoder, which stores that weight in (H, W, C)
  order (:class:`~sarl_cli.methods.nets.FeatureMapLinear`), so no call permutes it;
- ``bf16 autocast``: the same under bfloat16 autocast, for issue #12's question whether
  bf16 frozen encoders pay at batch 1.

Prints, per way, the median env steps/s and ms per encoded frame over ``--repeats`` runs of
``--steps`` uniformly random steps, and each one's ratio to the first. The encoder is the
paper's architecture at a seeded initialisation: its cost does not depend on its weights.

    python benchmarks/frozen_encoder.py --steps 1000 --repeats 3
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from robot_throughput import random_steps_per_second  # noqa: E402  (beside this script)

import sarl_cli  # noqa: F401  (registers the envs)
from sarl_cli.methods import ReprConfig
from sarl_cli.policy.latent_env import LatentCache, LatentObservation
from sarl_cli.repr.api import Representation
from sarl_cli.repr.train import build_model

ENV_ID = "sarl/Robot3-v0"


def permute_every_call(encoder):
    """The encoder as it was: the weight held C-major, permuted to (H, W, C) on every call."""
    fc = encoder.head[0]
    c_major = fc.columns_to_chw(fc.weight).contiguous()
    fc.forward = lambda maps: F.linear(
        maps.permute(0, 2, 3, 1).flatten(1), fc.columns_to_hwc(c_major), fc.bias
    )
    return contextlib.nullcontext()


def hwc_weight(encoder):
    return contextlib.nullcontext()


def hwc_weight_bf16(encoder):
    return torch.autocast("cpu", dtype=torch.bfloat16)


WAYS = {
    "fp32, weight permuted per call": permute_every_call,
    "fp32, weight (H,W,C)-major": hwc_weight,
    "bf16 autocast": hwc_weight_bf16,
}


def run(way, steps: int) -> tuple[float, float]:
    """(env steps/s, ms per encoded frame) of ``steps`` random steps through a fresh encoder."""
    torch.manual_seed(0)
    env = gym.make(ENV_ID)
    model = build_model(ReprConfig(method="sarl"), env.observation_space.shape, 3, "cpu")
    rep = Representation(model.eval(), {"env_id": ENV_ID})
    cache = LatentCache(rep)
    context = WAYS[way](model.encoder)
    encode_seconds = 0.0
    encode = cache.representation.encode

    def timed_encode(obs, state=None):
        nonlocal encode_seconds
        start = time.perf_counter()
        latent = encode(obs, state)
        encode_seconds += time.perf_counter() - start
        return latent

    cache.representation.encode = timed_encode
    with context:
        rate = random_steps_per_second(LatentObservation(env, cache), steps)
    return rate, 1e3 * encode_seconds / max(cache.misses, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    results = {way: [] for way in WAYS}
    for _ in range(args.repeats):  # interleaved, so load drifts hit every way alike
        for way in WAYS:
            results[way].append(run(way, args.steps))
    base = statistics.median(r[0] for r in results[next(iter(WAYS))])
    print(f"{ENV_ID}, {args.steps} random steps x {args.repeats}, 1 torch thread (medians)")
    for way, runs in results.items():
        rate = statistics.median(r[0] for r in runs)
        ms = statistics.median(r[1] for r in runs)
        spread = np.ptp([r[0] for r in runs])
        print(
            f"  {way:32s} {rate:7.1f} steps/s (range {spread:5.1f})  {ms:6.2f} ms/frame  "
            f"x{rate / base:.2f}"
        )


if __name__ == "__main__":
    main()
