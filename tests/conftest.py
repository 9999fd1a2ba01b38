"""Shared fixtures: small datasets collected once per test session."""

from __future__ import annotations

import pytest

from sarl_cli.console import StageProgress
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_a_temporary_folder(tmp_path_factory):
    """stable-baselines3 makes a folder under the system's temp dir for every model trained
    without a logger; the suite's go with its other temporary files."""
    mp = pytest.MonkeyPatch()
    mp.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3-logs")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def maze6_store(tmp_path_factory):
    """A 600-transition maze6 store (seed 0, 8 parallel envs) and its attributes."""
    out = tmp_path_factory.mktemp("data") / "maze6.zarr"
    attrs = collect(resolve_env("maze6"), CollectConfig(n_samples=600, seed=0, n_envs=8), out)
    return out, attrs


@pytest.fixture(scope="session")
def tiny_maze_store(tmp_path_factory):
    """A 3x3 maze (9 distinct frames, cheap to encode) with 480 transitions."""
    out = tmp_path_factory.mktemp("data") / "tiny.zarr"
    env = resolve_env("sarl/Maze-v0", {"size": 3})
    collect(env, CollectConfig(n_samples=480, seed=0, n_envs=8), out)
    return out


@pytest.fixture(scope="session")
def tiny_policy_setup(tmp_path_factory):
    """A 3x3 maze and sarl + mdp-h representations good enough for policies to learn on it."""
    import torch

    from sarl_cli.methods import ReprConfig
    from sarl_cli.repr.stage import fit_representation

    folder = tmp_path_factory.mktemp("policy-setup")
    env = resolve_env("sarl/Maze-v0", {"size": 3})
    collect(env, CollectConfig(n_samples=1000, seed=0, n_envs=8), folder / "d.zarr")
    paths = {}
    for method in ("sarl", "mdp-h"):
        config = ReprConfig(method=method, epochs=30, lr=3e-3)
        run = fit_representation(
            folder / "d.zarr", config, torch.device("cpu"), folder / f"{method}.pt", False
        )
        paths[method] = run.path
    return paths


class ProgressRecorder(StageProgress):
    """A StageProgress that remembers what a stage reported:
    ``calls[start|advance|log|status]``."""

    def __init__(self) -> None:
        self.calls: dict[str, list] = {"start": [], "advance": [], "log": [], "status": []}
        super().__init__(
            lambda description, total: self.calls["start"].append((description, total)),
            lambda count: self.calls["advance"].append(count),
            lambda line: self.calls["log"].append(line),
            status=lambda text: self.calls["status"].append(text),
        )


@pytest.fixture
def recorder() -> ProgressRecorder:
    return ProgressRecorder()
