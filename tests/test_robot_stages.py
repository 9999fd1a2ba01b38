"""The robot through every stage: collect, fit-repr (all five methods), fit-policy (td3 and
dqn), and the plots that read their outputs, on a tiny budget."""

from __future__ import annotations

import json
import math

import pytest
import torch
from typer.testing import CliRunner

from sarl_cli.cli import app
from sarl_cli.data import load_dataset
from sarl_cli.methods import METHODS

runner = CliRunner()
SMALL_FIT = ("--epochs", "1", "--set", "batch_size=64")


def invoke(*args: str):
    result = runner.invoke(app, list(args))
    assert result.exit_code == 0, result.output
    return result


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    """A 320-transition robot8 dataset in a fresh folder, as ``sarl collect`` writes it."""
    folder = tmp_path_factory.mktemp("robot")
    invoke(
        "collect",
        "--env",
        "robot8",
        "--samples",
        "320",
        "--n-envs",
        "4",
        "--out",
        str(folder / "datasets" / "robot8.zarr"),
    )
    return folder


def test_collect_stores_camera_frames_and_ground_truth(robot_run):
    data = load_dataset(robot_run / "datasets" / "robot8.zarr")
    assert data["obs"].shape == (320, 48, 48, 3) and data["state"].shape == (320, 4)
    assert data.meta["n_actions"] == 8 and set(data["action"]) == set(range(8))
    # consecutive rows of one stream continue each other: next_state is the next row's state
    same = data["episode"][:-4] == data["episode"][4:]
    assert torch.equal(
        torch.from_numpy(data["next_state"][:-4][same]), torch.from_numpy(data["state"][4:][same])
    )


#: The learned methods train on robot frames in the default run through sarl (the rest, whose
#: maze runs test_methods.py holds, under -m slow); the references (oracle, random) are cheap.
ROBOT_FITS = [
    m if m == "sarl" or not METHODS[m].trainable else pytest.param(m, marks=pytest.mark.slow)
    for m in sorted(METHODS)
]


@pytest.mark.parametrize("method", ROBOT_FITS)
def test_fit_repr_every_method(robot_run, method):
    out = robot_run / "runs" / "repr" / f"robot8-{method}-s0.pt"
    invoke(
        "fit-repr",
        "--method",
        method,
        "--data",
        str(robot_run / "datasets" / "robot8.zarr"),
        "--out",
        str(out),
        *SMALL_FIT,
    )
    metrics = json.loads(out.with_name(out.name + ".json").read_text())["metrics"]
    # one epoch on 320 frames learns little; these are the metrics' ranges, not their quality
    assert math.isfinite(metrics["probe_r2"]) and metrics["probe_r2"] <= 1
    if METHODS[method].trainable:
        assert 0 <= metrics["hits_at_1"] <= metrics["mrr"] <= 1
    else:  # a reference has no latent model to rank predictions with
        assert "hits_at_1" not in metrics
    if method == "oracle":  # x, y, cos and sin of the heading, distance: linear in itself
        assert metrics["probe_r2"] == pytest.approx(1.0) and metrics["n_train"] > 0
    assert "knn_cell_accuracy" not in metrics  # a grid-maze metric only
    has_decoder = METHODS[method].has_action_encoder
    assert ("decoder_min_share" in metrics) == has_decoder
    if has_decoder:  # the rarest of the 8 actions gets at most an even share of the box
        assert 0 <= metrics["decoder_min_share"] <= 1 / 8


@pytest.mark.parametrize(
    "algo, method",
    [("td3", "sarl"), pytest.param("dqn", "mdp-h", marks=pytest.mark.slow)],  # DQN: -m slow
)
def test_fit_policy_and_success_curves(robot_run, algo, method, monkeypatch):
    monkeypatch.chdir(robot_run)
    rep = robot_run / "runs" / "repr" / f"robot8-{method}-s0.pt"
    if not rep.exists():
        invoke("fit-repr", "--method", method, "--out", str(rep), *SMALL_FIT)
    invoke(
        "fit-policy",
        "--algo",
        algo,
        "--repr",
        str(rep),
        "--steps",
        "200",
        "--seeds",
        "2",
        "--eval-every",
        "100",
        "--set",
        "eval_episodes=1",
        "--set",
        "start_steps=100",
    )
    group = robot_run / "runs" / "policy" / f"robot8-{algo}-{method}"
    evals = [
        json.loads(line) for line in (group / "seed-1" / "evals.jsonl").read_text().splitlines()
    ]
    assert [e["env_step"] for e in evals] == [100, 200]
    assert all("mean_excess_steps" not in e for e in evals)  # no shortest path off the grid
    result = invoke("plot", "curves", str(group), "--out", str(robot_run / "figures"), "--force")
    note = json.loads((robot_run / "figures" / "curves-robot8.json").read_text())
    assert note["y"] == "success ratio" and note["runs"] == [str(group)], result.output


def test_pca_of_the_robot_defaults_to_three_components(robot_run, monkeypatch):
    monkeypatch.chdir(robot_run)
    rep = robot_run / "runs" / "repr" / "robot8-sarl-s0.pt"
    if not rep.exists():
        invoke("fit-repr", "--method", "sarl", "--out", str(rep), *SMALL_FIT)
    invoke("plot", "pca", str(rep), "--out", str(robot_run / "figures"), "--force")
    note = json.loads((robot_run / "figures" / "robot8-sarl-s0-pca.json").read_text())
    assert note["components"] == 3
