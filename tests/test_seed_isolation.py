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
import torch
from seed_isolation_check import AGENTS, GROUPS, differences

from sarl_cli.repr.row_blocks import BLOCK_ROWS, RowBlocks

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


#: The one emulated path the default suite runs (the others: ``pytest -m slow``).
DEFAULT_EMULATED = "all-avx2"


@pytest.mark.parametrize(
    "name",
    [n if n == DEFAULT_EMULATED else pytest.param(n, marks=pytest.mark.slow) for n in EMULATED],
)
def test_seed_isolation_holds_on_emulated_kernel_paths(name):
    env = {**os.environ, **EMULATED[name]}
    done = subprocess.run(
        [sys.executable, str(CHECK)], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("identical") == len(AGENTS) * (len(GROUPS) - 1)
    if "ATEN_CPU_CAPABILITY" in EMULATED[name]:  # the override took: ATen runs that level
        assert f"cpu capability {EMULATED[name]['ATEN_CPU_CAPABILITY'].upper()}" in done.stdout


def test_a_frame_encodes_to_the_same_bits_alone_in_any_batch_and_from_the_cache(
    tiny_policy_setup,
):
    """A frame's latent is the bits of encoding it alone, whichever frames share the call or
    missed the cache beside it, in whatever order (the frames of a group's seeds share the
    cache)."""
    import sarl_cli
    from sarl_cli.repr.latent_cache import LatentCache

    rep = sarl_cli.load_representation(tiny_policy_setup["sarl"])
    frames = np.random.default_rng(0).integers(0, 256, (20, *rep.model.obs_shape), np.uint8)
    alone = np.stack([rep.encode(frame) for frame in frames])
    assert np.array_equal(rep.encode(frames), alone)  # 20 rows: two blocks
    assert np.array_equal(rep.encode(frames[3:9]), alone[3:9])
    assert np.array_equal(LatentCache(rep).encode(frames), alone)
    cache = LatentCache(rep)
    cache.encode(frames[4:1:-1])
    assert np.array_equal(cache.encode(frames), alone)
    assert (cache.hits, cache.misses) == (3, 20)
    # the model's own batch forward is the same computation up to rounding
    with torch.no_grad():
        batched = rep.model.encode_many(torch.from_numpy(frames)).numpy()
    np.testing.assert_allclose(batched, alone, rtol=1e-4, atol=1e-5)


class Counted(torch.nn.Module):
    """A module that counts its calls; ``leaky`` adds the block's mean row to every row, the
    way a kernel whose rounding depends on its neighbours would leak them."""

    def __init__(self, leaky: bool) -> None:
        super().__init__()
        self.linear, self.leaky, self.calls = torch.nn.Linear(6, 3), leaky, 0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        self.calls += 1
        out = self.linear(x)
        return out + 1e-3 * out.mean(0) if self.leaky else out


@pytest.mark.parametrize("leaky", [False, True])
def test_row_blocks_share_a_block_only_where_the_probe_finds_rows_independent(leaky):
    """Rows go 16 to a call when the probe finds the block row-independent, else one per call;
    either way a row's output is the bits of that row alone at the head of a block."""
    torch.manual_seed(0)
    module = Counted(leaky).requires_grad_(False)
    blocks = RowBlocks(module)
    rows = torch.randn(20, 6)
    blocks(rows[:1])  # the probe runs on first use
    module.calls = 0
    out = blocks(rows)
    assert module.calls == (20 if leaky else -(-20 // BLOCK_ROWS))
    for i in (0, 7, 19):
        assert torch.equal(out[i], blocks(rows[i : i + 1])[0])
    assert blocks._shared == {next(iter(blocks._shared)): not leaky}


def test_a_policy_checkpoint_records_its_numerics_and_info_shows_them(
    tiny_policy_setup, tmp_path, monkeypatch
):
    """The CPU, ATen's capability, the libraries, the thread count the seeds ran on, the
    kernel settings in force and the calls that kept the seeds apart."""
    from typer.testing import CliRunner

    from sarl_cli.checkpoint import load_checkpoint
    from sarl_cli.cli import app
    from sarl_cli.policy.config import PolicyConfig
    from sarl_cli.policy.engine.isolation import CALLS
    from sarl_cli.policy.stage import fit_policies
    from sarl_cli.precision import cpu_model

    monkeypatch.setenv("MKL_CBWR", "AUTO")
    config = PolicyConfig(algo="dqn", steps=60, start_steps=20, eval_every=60, eval_episodes=1)
    env = ("sarl/Maze-v0", {"size": 3})
    fit_policies(config, [0], tiny_policy_setup["mdp-h"], *env, tmp_path, workers=1)
    checkpoint = tmp_path / "seed-0" / "checkpoint.pt"
    numerics = load_checkpoint(checkpoint, "policy")[0]["numerics"]
    assert numerics["processor"] == cpu_model()
    assert numerics["aten_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert numerics["torch_threads"] == 1
    assert numerics["kernel_settings"]["MKL_CBWR"] == "AUTO"
    assert numerics["libraries"]["torch"] == torch.__version__
    assert numerics["seed_isolation"] == CALLS
    shown = CliRunner().invoke(app, ["info", str(checkpoint)], env={"COLUMNS": "400"})
    assert shown.exit_code == 0 and "numerics" in shown.output
    assert cpu_model() in shown.output


def test_fresh_allocations_are_aligned_as_the_seed_parts_assume():
    """seed_parts hands a seed a view only where it is aligned like a fresh allocation, which
    is what a seed alone is handed; that holds if torch aligns every CPU allocation so."""
    from sarl_cli.policy.agents.protocol import ALIGNMENT, seed_parts

    assert all(torch.empty(n).data_ptr() % ALIGNMENT == 0 for n in (1, 5, 7, 64, 1000))
    group = torch.arange(3 * 5, dtype=torch.float32).view(3, 5)  # rows 20 bytes apart
    parts = seed_parts(group)
    assert all(p.data_ptr() % ALIGNMENT == 0 and p.is_contiguous() for p in parts)
    assert [p.tolist() for p in parts] == group.tolist()
