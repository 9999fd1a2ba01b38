"""Seed isolation by construction: a seed computes alone what it computes among 3, 8 or 10
others, bit for bit, on this CPU's kernels and on every other path this machine can be made
to take (ATen's vector level, oneDNN's and MKL's instruction sets, MKL's conditional
reproducibility modes), because every computation on its numbers is a call of its own.

The end-to-end form (whole runs, alone, among 8 and in a worker) is in test_batched_seeds.py
and test_continuous_policy.py.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from seed_isolation_check import AGENTS, GROUPS, differences

CHECK = Path(__file__).with_name("seed_isolation_check.py")

#: Kernel paths other than this CPU's own, each forced through the variable that selects it.
EMULATED = {
    "aten-avx2": {"ATEN_CPU_CAPABILITY": "avx2"},
    "aten-default": {"ATEN_CPU_CAPABILITY": "default"},
    "onednn-avx2": {"ONEDNN_MAX_CPU_ISA": "AVX2"},
    "mkl-avx2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "mkl-cbwr-compatible": {"MKL_CBWR": "COMPATIBLE"},
    "all-avx2": {
        "ATEN_CPU_CAPABILITY": "avx2",
        "ONEDNN_MAX_CPU_ISA": "AVX2",
        "MKL_ENABLE_INSTRUCTIONS": "AVX2",
    },
}


@pytest.mark.parametrize("size", [s for s in GROUPS if s > 1])
@pytest.mark.parametrize("agent", list(AGENTS))
def test_a_seed_computes_the_same_bits_alone_and_among_others(agent, size):
    """Acting, exploring, greedy evaluation, six updates' metrics and the whole final state
    (weights, targets, Adam moments, noise stream) of seed 3, alone and in a group."""
    assert differences(agent, size) == 0


@pytest.mark.parametrize("name", list(EMULATED))
def test_seed_isolation_holds_on_emulated_kernel_paths(name):
    env = {**os.environ, **EMULATED[name]}
    done = subprocess.run(
        [sys.executable, str(CHECK)], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("identical") == len(AGENTS) * (len(GROUPS) - 1)
    if "ATEN_CPU_CAPABILITY" in EMULATED[name]:  # the override took: ATen runs that level
        assert f"cpu capability {EMULATED[name]['ATEN_CPU_CAPABILITY'].upper()}" in done.stdout


def test_the_latent_cache_encodes_each_frame_as_alone(tiny_policy_setup):
    """A frame's cached latent is the bits of encoding it alone, whichever frames missed the
    cache beside it and in whatever order (the frames of a group's seeds share the cache)."""
    import sarl_cli
    from sarl_cli.policy.latent_env import LatentCache

    rep = sarl_cli.load_representation(tiny_policy_setup["sarl"])
    frames = np.random.default_rng(0).integers(0, 256, (7, *rep.model.obs_shape), np.uint8)
    alone = np.stack([rep.encode(frame) for frame in frames])
    together = LatentCache(rep).encode(frames)
    assert np.array_equal(together, alone)
    cache = LatentCache(rep)
    cache.encode(frames[4:1:-1])
    assert np.array_equal(cache.encode(frames), alone)
    assert (cache.hits, cache.misses) == (3, 7)
