"""fit-repr --compile: compiled losses match eager ones, and a failed compilation (here: no C++
compiler on PATH, so TorchInductor cannot build its kernels) continues eagerly in one line."""

from __future__ import annotations

import pytest
import torch

from sarl_cli.data import load_dataset
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.train import train_representation

#: fp32 compiled against eager, per epoch mean of every loss term (training and held out):
#: |compiled − eager| ≤ 1e-4 · |eager| + 1e-5 (the kernels sum in another order).
COMPILE_RTOL, COMPILE_ATOL = 1e-4, 1e-5

CONFIG = ReprConfig(epochs=2, batch_size=128, patience=0, precision="fp32")


def _train(dataset, compile: bool, notes: list[str]):
    return train_representation(
        dataset, CONFIG, torch.device("cpu"), compile=compile, on_note=notes.append
    )


@pytest.fixture
def no_compiler(monkeypatch, tmp_path):
    """No C++ compiler on PATH, and an empty TorchInductor cache (no kernels built before)."""
    import torch._inductor.config as inductor

    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.delenv("CXX", raising=False)
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path / "inductor"))
    torch._dynamo.reset()
    with inductor.patch({"cpp.cxx": (None, "g++")}):  # g++ looked up on PATH, not $CXX
        yield
    torch._dynamo.reset()


@pytest.mark.slow  # imports TorchInductor: --compile is opt-in
def test_without_a_compiler_compile_says_so_once_and_trains_eagerly(tiny_maze_store, no_compiler):
    dataset = load_dataset(tiny_maze_store)
    notes: list[str] = []
    compiled = _train(dataset, True, notes)
    assert len(notes) == 1, notes
    assert notes[0].startswith("torch.compile failed, continuing eagerly: ")
    assert "compiler" in notes[0].lower() and "\n" not in notes[0]
    assert not compiled.losses.compiled and compiled.losses.failure
    eager = _train(dataset, False, [])
    assert compiled.history == eager.history  # the failed step was redone eagerly


@pytest.mark.slow
def test_compiled_losses_match_eager_ones(tiny_maze_store):
    """One compilation of the training step and the held-out evaluation: 10-60 s here."""
    dataset = load_dataset(tiny_maze_store)
    notes: list[str] = []
    torch._dynamo.reset()
    compiled = _train(dataset, True, notes)
    eager = _train(dataset, False, [])
    assert compiled.losses.compiled and compiled.losses.compile_seconds > 0, notes
    assert len(notes) == 1 and notes[0].startswith("torch.compile: ")
    for ours, reference in zip(compiled.history, eager.history, strict=True):
        assert ours.keys() == reference.keys()
        for name, value in reference.items():
            assert ours[name] == pytest.approx(value, rel=COMPILE_RTOL, abs=COMPILE_ATOL), name
