"""Learning-curve statistics and `sarl plot curves` on constructed run folders."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from sarl_cli.checkpoint import save_checkpoint
from sarl_cli.cli import app
from sarl_cli.plotting.curves import (
    RunGroup,
    best_of,
    binned,
    bootstrap_interval,
    curves_figure,
    load_group,
)


def policy_metadata(env_id: str, steps: int, seed: int, episode_lines: int) -> dict:
    """The metadata a policy checkpoint must carry (checkpoint.REQUIRED_METADATA)."""
    return {
        "algo": "dqn",
        "config": {"steps": steps},
        "env_id": env_id,
        "env_kwargs": {},
        "seed": seed,
        "n_actions": 4,
        "latent_dim": 2,
        "inputs": {"representation": {"path": "r.pt", "sha256": "0", "method": "mdp-h"}},
        "progress": {
            "env_step": steps,
            "episodes": episode_lines,
            "episode_lines": episode_lines,
            "eval_lines": 0,
            "complete": True,
        },
        "rng": {},
    }


def make_run(folder, env_id, lengths_per_seed, steps=1000):
    for seed, lengths in enumerate(lengths_per_seed):
        seed_dir = folder / f"seed-{seed}"
        seed_dir.mkdir(parents=True)
        meta = policy_metadata(env_id, steps, seed, len(lengths))
        save_checkpoint(seed_dir / "checkpoint.pt", "policy", {"w": torch.zeros(1)}, meta, False)
        step, lines = 0, []
        for i, length in enumerate(lengths):
            step += length
            lines.append(
                json.dumps(
                    {
                        "episode": i,
                        "env_step": step,
                        "length": length,
                        "return": -1.0,
                        "success": length < 50,
                    }
                )
            )
        (seed_dir / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def test_binned_means_and_forward_fill():
    edges = np.array([0, 10, 20, 30, 40])
    out = binned(np.array([5, 7, 25]), np.array([2.0, 4.0, 8.0]), edges)
    np.testing.assert_array_equal(out, [3.0, 3.0, 8.0, 8.0])


def test_best_of_picks_the_best_seeds_in_the_right_direction():
    curves = np.array([[5.0, 5], [1, 1], [9, 9], [2, 2]])
    steps = np.array([0.0, 1.0])
    lower = RunGroup("a", "sarl/Maze6-v0", steps, curves, True, "")
    higher = RunGroup("a", "sarl/Robot3-v0", steps, curves, False, "")
    assert sorted(best_of(lower)[:, 0]) == [1, 2, 5]
    assert sorted(best_of(higher)[:, 0]) == [2, 5, 9]


def test_bootstrap_interval_brackets_the_mean():
    curves = np.random.default_rng(0).normal(10, 1, size=(10, 5))
    low, high = bootstrap_interval(curves)
    mean = curves.mean(axis=0)
    assert np.all(low <= mean) and np.all(mean <= high) and np.all(high - low < 2)
    same = np.ones((4, 3))
    np.testing.assert_array_equal(bootstrap_interval(same)[0], same[0])


def test_load_group_reads_steps_per_episode_for_mazes(tmp_path):
    run = make_run(tmp_path / "maze6-td3-sarl", "sarl/Maze6-v0", [[100] * 10, [20] * 50])
    group = load_group(run)
    assert group.curves.shape == (2, 40) and group.lower_is_better
    first, second = group.curves
    assert np.isnan(first[0]) and np.all(first[~np.isnan(first)] == 100)  # no episode ended yet
    assert np.all(second == 20)


def test_cli_curves_default_is_the_newest_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    root = tmp_path / "runs" / "policy"
    make_run(root / "maze14-td3-sarl", "sarl/Maze14-v0", [[40] * 25] * 3)
    make_run(root / "maze14-dqn-mdp-h", "sarl/Maze14-v0", [[60] * 16] * 3)
    result = CliRunner().invoke(app, ["plot", "curves"])
    assert result.exit_code == 0, result.output
    inputs = json.loads((tmp_path / "figures" / "curves-maze14.json").read_text())
    assert len(inputs["runs"]) == 2 and inputs["y"] == "steps per episode"
    make_run(root / "maze6-td3-sarl", "sarl/Maze6-v0", [[10] * 100])
    mixed = CliRunner().invoke(
        app,
        ["plot", "curves", str(root / "maze6-td3-sarl"), str(root / "maze14-td3-sarl"), "--force"],
    )
    assert mixed.exit_code != 0 and "different envs" in mixed.output
    empty = CliRunner().invoke(app, ["plot", "curves", str(tmp_path)])
    assert empty.exit_code != 0 and "no seed with a readable checkpoint" in empty.output


def test_figures_stay_honest_for_few_seeds(tmp_path):
    few = load_group(make_run(tmp_path / "few", "sarl/Maze6-v0", [[20] * 30] * 2))
    many = load_group(make_run(tmp_path / "many", "sarl/Maze6-v0", [[30] * 30] * 6))
    # an optimal maze6 policy walks the Manhattan distance to the goal (5, 5) from each start
    optimum = np.mean([10 - r - c for r in range(6) for c in range(6) if (r, c) != (5, 5)])
    assert few.optimum == pytest.approx(optimum)
    alone = curves_figure([few])
    assert len(alone.axes) == 1  # no "best 3" panel that would repeat "all seeds"
    both = curves_figure([few, many])
    left, right = both.axes
    labels = [t.get_text() for t in left.get_legend().get_texts()]
    assert "few (all n=2 < 3)" in labels and "many (best 3 of n=6)" in labels
    assert {t.get_text() for t in right.get_legend().get_texts()} >= {"few (n=2)", "many (n=6)"}
    assert len(right.collections) == 1  # a bootstrap band for n=6 only
    shortest = [line for line in right.lines if line.get_linestyle() == "--"]
    assert len(shortest) == 1 and shortest[0].get_ydata()[0] == pytest.approx(optimum)
