"""Stage 2 end to end: checkpoints, the public loading API and the fit-repr CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import zarr
from typer.testing import CliRunner

import sarl_cli
from sarl_cli.checkpoint import FORMAT_VERSION, CheckpointError, load_checkpoint, save_checkpoint
from sarl_cli.cli import app
from sarl_cli.data import load_dataset
from sarl_cli.errors import SarlError
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.stage import fit_representation
from sarl_cli.repr_config import LEARNED_METHODS

runner = CliRunner()


def _fit(store, out, method="sarl", **settings):
    config = ReprConfig(method=method, epochs=1, batch_size=128, **settings)
    return fit_representation(store, config, torch.device("cpu"), out, force=False)


@pytest.mark.parametrize("method", sorted(LEARNED_METHODS))
def test_save_load_gives_identical_encodings(method, tiny_maze_store, tmp_path):
    run = _fit(tiny_maze_store, tmp_path / f"{method}.pt", method)
    rep = sarl_cli.load_representation(run.path)
    frames = load_dataset(tiny_maze_store)["obs"][:50]
    expected = run.model.encode_many(torch.from_numpy(frames)).numpy()
    np.testing.assert_array_equal(rep.encode(frames), expected)
    assert rep.encode(frames).shape == (50, 10) and rep.metadata["method"] == method
    actions = np.arange(50) % 4
    delta = rep.transition_delta(rep.encode(frames), actions)
    assert delta.shape == (50, 10) and np.isfinite(delta).all()
    if rep.has_action_encoder:
        latent_actions = rep.encode_actions(rep.encode(frames), actions)
        assert latent_actions.shape == (50, 5) and np.abs(latent_actions).max() <= 1
        assert rep.decode_actions(latent_actions).shape == (50,)
    else:
        with pytest.raises(SarlError, match="no action encoder"):
            rep.encode_actions(rep.encode(frames), actions)


def test_checkpoint_metadata_traces_its_inputs(tiny_maze_store, tmp_path):
    run = _fit(tiny_maze_store, tmp_path / "m.pt", "mdp-h", seed=4)
    meta, state = load_checkpoint(run.path, "representation")
    sidecar = json.loads((tmp_path / "m.pt.json").read_text())
    assert sidecar == meta
    dataset_meta = load_dataset(tiny_maze_store).meta
    assert meta["inputs"]["dataset"]["fingerprint"] == dataset_meta["fingerprint"]
    assert meta["config"] == ReprConfig(method="mdp-h", epochs=1, batch_size=128, seed=4).to_dict()
    assert meta["format_version"] == FORMAT_VERSION and meta["kind"] == "representation"
    assert meta["env_id"] == "sarl/Maze-v0" and len(meta["history"]) == 1
    for key in ("hits_at_1", "mrr", "probe_r2", "knn_cell_accuracy", "loss_transition"):
        assert key in meta["metrics"]
    assert all(isinstance(t, torch.Tensor) for t in state.values())
    # plain torch can read it without any pickled code
    torch.load(run.path, weights_only=True)


def test_existing_checkpoint_needs_force(tiny_maze_store, tmp_path):
    out = tmp_path / "x.pt"
    _fit(tiny_maze_store, out)
    before = out.read_bytes()
    with pytest.raises(SarlError, match="--force"):
        _fit(tiny_maze_store, out)
    assert out.read_bytes() == before


def test_bad_checkpoints_are_refused(tmp_path):
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"definitely not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable"):
        sarl_cli.load_representation(garbage)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        sarl_cli.load_representation(tmp_path / "missing.pt")
    policy = tmp_path / "policy.pt"
    save_checkpoint(policy, "policy", {"w": torch.zeros(2)}, {}, force=False)
    with pytest.raises(CheckpointError, match="policy checkpoint, not a representation"):
        sarl_cli.load_representation(policy)
    newer = tmp_path / "newer.pt"
    torch.save(
        {
            "metadata": {
                "format": "sarl.checkpoint",
                "format_version": FORMAT_VERSION + 1,
                "kind": "representation",
            },
            "state_dict": {},
        },
        newer,
    )
    with pytest.raises(CheckpointError, match="newer"):
        sarl_cli.load_representation(newer)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match="not a sarl checkpoint"):
        sarl_cli.load_representation(foreign)


def _one_line_error(result, fragment):
    assert result.exit_code != 0 and "Traceback" not in result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and fragment in lines[0], result.output


def test_cli_fit_repr(tiny_maze_store, tmp_path):
    out = tmp_path / "cli.pt"
    result = runner.invoke(
        app,
        [
            "fit-repr",
            "--method",
            "jsae-c",
            "--data",
            str(tiny_maze_store),
            "--epochs",
            "1",
            "--batch-size",
            "128",
            "--out",
            str(out),
            "--set",
            "hinge=0.5",
            "--device",
            "cpu",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "hits_at_1" in result.output and out.exists()
    assert load_checkpoint(out, "representation")[0]["config"]["hinge"] == 0.5


def test_cli_default_output_path(tiny_maze_store, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(
        app, ["fit-repr", "--data", str(tiny_maze_store), "--epochs", "1", "--seed", "7"]
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "runs" / "repr" / "Maze-v0-sarl-s7.pt").exists()


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--method", "vae"], "unknown method"),
        (["--epochs", "0"], "epochs must be positive"),
        (["--set", "hinge=oops"], "expects float"),
        (["--set", "colour=1"], "unknown setting"),
        (["--set", "w_reward=NaN"], "finite number"),
        (["--device", "tpu"], "--device"),
    ],
)
def test_cli_fit_repr_bad_input(args, fragment, tiny_maze_store, tmp_path):
    out = tmp_path / "bad.pt"
    base = ["fit-repr", "--data", str(tiny_maze_store), "--epochs", "1", "--out", str(out)]
    _one_line_error(runner.invoke(app, base + args), fragment)
    assert not out.exists()


def test_cli_fit_repr_bad_datasets(tiny_maze_store, tmp_path):
    _one_line_error(
        runner.invoke(app, ["fit-repr", "--data", str(tmp_path / "no.zarr")]), "no dataset"
    )
    import shutil

    broken = tmp_path / "broken.zarr"
    shutil.copytree(tiny_maze_store, broken)
    zarr.open_group(str(broken), mode="r+").attrs["complete"] = False
    _one_line_error(runner.invoke(app, ["fit-repr", "--data", str(broken)]), "incomplete")


def test_the_api_takes_single_frames_and_introduces_itself(tiny_maze_store, tmp_path):
    import sarl_cli

    assert {"load_representation", "load_policy"} <= set(dir(sarl_cli))
    run = _fit(tiny_maze_store, tmp_path / "r.pt", method="sarl")
    rep = sarl_cli.load_representation(run.path)
    frames = load_dataset(tiny_maze_store)["obs"][:4]
    one = rep.encode(frames[0])
    assert one.shape == (rep.latent_dim,)
    np.testing.assert_allclose(one, rep.encode(frames)[0], rtol=1e-5, atol=1e-6)
    assert repr(rep) == (
        "Representation(method='sarl', env='sarl/Maze-v0', latent_dim=10, action_dim=5, "
        "device='cpu')"
    )


@pytest.mark.parametrize("method", ["sarl", "mdp-h"])
def test_action_dim_is_the_latent_actions_width_or_none(method, tiny_maze_store, tmp_path):
    """``Representation.action_dim`` is what its repr prints: ā's size where the method learns
    latent actions (the width of ``encode_actions``), None where it learns none."""
    rep = sarl_cli.load_representation(_fit(tiny_maze_store, tmp_path / "r.pt", method).path)
    if method == "sarl":
        data = load_dataset(tiny_maze_store)
        z = rep.encode(data["obs"][:4])
        assert rep.action_dim == 5 == rep.encode_actions(z, data["action"][:4]).shape[1]
        assert f"action_dim={rep.action_dim}" in repr(rep)
    else:
        assert rep.action_dim is None and "action_dim" not in repr(rep)
