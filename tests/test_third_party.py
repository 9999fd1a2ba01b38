"""Third-party gymnasium envs through every stage: MiniGrid, CartPole from pixels, Atari, and a
user's own env module; the frames recipe, vector collection and one-line errors."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from cli_helpers import assert_one_line_error, invoke

from sarl_cli.data import load_dataset, read_metadata
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.envs.frame_wrappers import resize_frame
from sarl_cli.envs.third_party import (
    ObsSpec,
    WrapperSpec,
    make_env,
    parse_obs_size,
    wrapper_specs,
)
from sarl_cli.errors import UsageError
from sarl_cli.methods.nets import PixelDecoder
from sarl_cli.repr.api import load_representation
from sarl_cli.repr.stage import NEEDS_GROUND_TRUTH

ROOT = Path(__file__).resolve().parents[1]
MINIGRID = "minigrid:MiniGrid-Empty-5x5-v0"
#: MiniGrid's dict observation made a 40x40 frame by two of its own wrappers.
MINIGRID_FRAMES = [
    "--wrapper",
    "minigrid.wrappers:RGBImgObsWrapper",
    "--wrapper",
    "minigrid.wrappers:ImgObsWrapper",
    "--wrapper-kwarg",
    "RGBImgObsWrapper.tile_size=8",
]
MINIGRID_OBS = ObsSpec(
    (
        WrapperSpec("minigrid.wrappers:RGBImgObsWrapper", {"tile_size": 8}),
        WrapperSpec("minigrid.wrappers:ImgObsWrapper"),
    )
)


def env_of(meta: dict):
    """The env a dataset's metadata describes, rebuilt as every later stage rebuilds it."""
    return make_env(meta["env_id"], meta["env_kwargs"], ObsSpec.from_attrs(meta))


def replay_stream(data, stream: int) -> int:
    """Replay one collection stream through a plain (not vectorised) env and compare every
    row; returns how many episodes ended in it. Copy ``i`` is seeded ``seed + i``."""
    meta, n = data.meta, data.meta["n_envs"]
    env = env_of(meta)
    obs, info = env.reset(seed=meta["seed"] + stream)
    rows = np.arange(stream, len(data), n)
    ended = 0
    for row in rows:
        np.testing.assert_array_equal(data["obs"][row], obs)
        if meta["state_dim"]:
            np.testing.assert_allclose(data["state"][row], info["state"])
        obs, reward, terminated, truncated, info = env.step(int(data["action"][row]))
        np.testing.assert_array_equal(data["next_obs"][row], obs)  # the true last frame too
        assert data["reward"][row] == np.float32(reward)
        assert data["terminated"][row] == terminated
        assert data["truncated"][row] == (truncated and not terminated)
        if meta["state_dim"]:
            np.testing.assert_allclose(data["next_state"][row], info["state"])
        if terminated or truncated:
            ended += 1
            obs, info = env.reset()
    return ended


# --- the frames recipe ----------------------------------------------------------------------


def test_resize_averages_areas_when_shrinking():
    frame = np.zeros((4, 6, 3), np.uint8)
    frame[:2, :3] = 200  # one 2x3 block bright, the rest dark
    frame[2:, 3:] = 40
    small = resize_frame(frame, (2, 2))
    assert small.shape == (2, 2, 3) and small.dtype == np.uint8
    np.testing.assert_array_equal(small[..., 0], [[200, 0], [0, 40]])  # block means
    line = np.zeros((60, 60, 1), np.uint8)
    line[:, 30] = 255  # a one-pixel line survives a 6x shrink as a faint one, not as nothing
    column = resize_frame(line, (10, 10))[:, :, 0]
    assert column.shape == (10, 10) and abs(int(column.max()) - 255 / 6) <= 0.5
    assert (column > 0).sum() == 10  # one faint column, nothing elsewhere
    assert resize_frame(frame, (8, 12)).shape == (8, 12, 3)  # growing: bilinear
    assert resize_frame(frame, (4, 6)) is frame


def test_obs_size_and_wrapper_kwargs_parse():
    assert parse_obs_size("48") == (48, 48)
    assert parse_obs_size("84x96") == parse_obs_size("84 96") == parse_obs_size("84,96")
    assert parse_obs_size(None) is None
    for bad in ("abc", "3", "1x2x3", ""):
        with pytest.raises(UsageError):
            parse_obs_size(bad)
    specs = wrapper_specs(["a.b:One", "a.b:Two"], ["One.x=1", "2.y=[1, 2]", "Two.z=text"])
    assert [s.kwargs for s in specs] == [{"x": 1}, {"y": [1, 2], "z": "text"}]
    assert wrapper_specs(["a:One"], ["k=true"])[0].kwargs == {"k": True}
    for bad in (["k=1"], ["Three.k=1"], ["3.k=1"], ["nokey"]):
        with pytest.raises(UsageError):
            wrapper_specs(["a:One", "a:Two"], bad)


@pytest.mark.parametrize("hw", [(50, 50), (48, 48), (40, 40), (7, 9), (52, 40), (33, 47)])
def test_pixel_decoder_fits_any_frame(hw):
    decoder = PixelDecoder(10, (*hw, 3))
    assert tuple(decoder(torch.zeros(2, 10)).shape) == (2, 3, *hw)


def test_pixel_decoder_keeps_the_paper_sizes_weights():
    """The 50x50 and 48x48 decoders are the ones earlier checkpoints hold."""
    shapes = {k: tuple(v.shape) for k, v in PixelDecoder(10, (50, 50, 3)).state_dict().items()}
    assert shapes["fc.0.4.weight"] == (32 * 12 * 12, 64) and shapes["deconvs.4.weight"] == (
        32,
        3,
        3,
        3,
    )
    last = PixelDecoder(10, (48, 48, 3)).deconvs[4]
    assert isinstance(last, torch.nn.Conv2d) and last.padding == (1, 1)


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--env", "NoSuchEnv-v0"], "unknown env 'NoSuchEnv-v0'"),
        (["--env", "no_such_module:Foo-v0"], "cannot import module 'no_such_module'"),
        (["--env", "minigrid:NoSuchGrid-v0"], "unknown env 'minigrid:NoSuchGrid-v0'"),
        (["--env", MINIGRID, "--wrapper", "minigrid.wrappers:NoSuch"], "has no 'NoSuch'"),
        (["--env", MINIGRID, "--wrapper", "no_such_mod:Wrap"], "cannot import module"),
        (["--env", MINIGRID, "--wrapper", "minigrid.wrappers"], "module:Class"),
        (["--env", "sarl_test_envs:MultiDiscreteActions-v0"], "has action space MultiDiscrete"),
        (["--env", "CartPole-v1"], "pass --pixels"),
        (["--env", MINIGRID], "not HWC uint8 images"),
        (["--env", "sarl_test_envs:NoRender-v0", "--pixels"], "does not render rgb_array"),
        (["--env", "sarl_test_envs:BrokenRender-v0", "--pixels"], "fails to render"),
        (["--env", MINIGRID, *MINIGRID_FRAMES, "--env-kwarg", "colour=red"], "bad env kwargs"),
        (["--env", MINIGRID, *MINIGRID_FRAMES, "--wrapper-kwarg", "k=1"], "say which"),
        (["--env", MINIGRID, *MINIGRID_FRAMES, "--obs-size", "5"], "at least 7"),
        (["--env", "CartPole-v1", "--pixels", "--env-kwarg", "render_mode=human"], "render_mode"),
    ],
)
def test_bad_third_party_input_is_one_line(tmp_path, args, fragment):
    out = tmp_path / "bad.zarr"
    assert_one_line_error(invoke("collect", "--samples", "20", "--out", out, *args), fragment)
    assert not out.exists()


# --- MiniGrid through every stage -------------------------------------------------------------


@pytest.fixture(scope="module")
def minigrid_run(tmp_path_factory):
    """collect -> fit-repr (sarl, mdp-h) -> fit-policy (td3, dqn) -> plot, as a user types it."""
    root = tmp_path_factory.mktemp("minigrid")
    data = root / "grid.zarr"
    steps = [
        ["collect", "--env", MINIGRID, *MINIGRID_FRAMES, "--env-kwarg", "max_steps=12"]
        + ["--samples", 480, "--n-envs", 8, "--out", data],
        ["fit-repr", "--method", "sarl", "--data", data, "--epochs", 2, "--out", root / "s.pt"],
        ["fit-repr", "--method", "mdp-h", "--data", data, "--epochs", 1, "--out", root / "m.pt"],
    ]
    for algo, rep in (("td3", "s.pt"), ("dqn", "m.pt")):
        steps.append(
            ["fit-policy", "--algo", algo, "--repr", root / rep, "--out", root / algo]
            + ["--steps", 200, "--eval-every", 100, "--set", "start_steps=50"]
            + ["--set", "eval_episodes=2"]
        )
    steps.append(["plot", "pca", root / "s.pt", "--out", root / "figs", "--max-points", 300])
    steps.append(["plot", "curves", root / "td3", root / "dqn", "--out", root / "figs"])
    outputs = []
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for args in steps:
            result = invoke(*args)
            assert result.exit_code == 0, (args, result.output)
            outputs.append(result.output)
    finally:  # later tests (float-rounding equivalences) run at the default thread count
        torch.set_num_threads(threads)
    return root, outputs


def test_minigrid_dataset_records_its_recipe_and_replays(minigrid_run):
    root, _ = minigrid_run
    data = load_dataset(root / "grid.zarr")
    meta = data.meta
    assert meta["env_id"] == MINIGRID and meta["env_kwargs"] == {"max_steps": 12}
    assert meta["wrappers"] == [
        {"class": "minigrid.wrappers:RGBImgObsWrapper", "kwargs": {"tile_size": 8}},
        {"class": "minigrid.wrappers:ImgObsWrapper", "kwargs": {}},
    ]
    assert meta["obs_shape"] == [40, 40, 3] and meta["n_actions"] == 7
    assert meta["state_dim"] == 0 and meta["state_source"] == "none"
    assert meta["max_episode_steps"] is None  # MiniGrid ends its own episodes (max_steps)
    assert data["state"].shape == (480, 0)
    # Streams replay through a plain env: every final next_obs is the true last frame.
    ended = sum(replay_stream(data, stream) for stream in (0, 7))
    assert ended >= 4 and data["truncated"].sum() > 0
    final = np.flatnonzero(data["terminated"] | data["truncated"])
    following = final + meta["n_envs"]  # the same stream's next row: a new episode's frame
    following = following[following < len(data)]
    assert any(
        not np.array_equal(data["next_obs"][f], data["obs"][g])
        for f, g in zip(final, following, strict=False)
    )


def test_minigrid_representation_skips_ground_truth_metrics(minigrid_run):
    root, outputs = minigrid_run
    rep = load_representation(root / "s.pt")
    meta = rep.metadata
    assert "probe_r2" not in meta["metrics"] and "knn_cell_accuracy" not in meta["metrics"]
    assert meta["skipped_metrics"] == list(NEEDS_GROUND_TRUTH)
    assert 0 <= meta["metrics"]["hits_at_1"] <= 1 and meta["metrics"]["n_train"] > 0
    assert meta["env_obs"]["wrappers"][0]["kwargs"] == {"tile_size": 8}
    assert "no ground-truth state" in " ".join(outputs[1].split())
    frames = load_dataset(root / "grid.zarr")["obs"][:5]
    assert rep.encode(frames).shape == (5, 10)


def test_minigrid_policies_run_on_the_rebuilt_env(minigrid_run):
    root, _ = minigrid_run
    for algo in ("td3", "dqn"):
        seed = root / algo / "seed-0"
        episodes = [json.loads(line) for line in (seed / "episodes.jsonl").read_text().splitlines()]
        evals = [json.loads(line) for line in (seed / "evals.jsonl").read_text().splitlines()]
        assert sum(e["length"] for e in episodes) <= 200 and len(episodes) >= 200 // 12
        assert all(e["success"] is None for e in episodes)  # MiniGrid has no is_success
        assert all(0 <= e["return"] <= 1 for e in episodes)  # its reward: 1 - 0.9 t/T at the goal
        assert [e["env_step"] for e in evals] == [100, 200]
        assert all("success_rate" not in e and 1 <= e["mean_length"] <= 12 for e in evals)
        meta = json.loads((seed / "checkpoint.pt.json").read_text())
        assert meta["env_obs"]["wrappers"][1]["class"] == "minigrid.wrappers:ImgObsWrapper"
        assert meta["progress"]["complete"] and meta["progress"]["env_step"] == 200


def test_minigrid_figures(minigrid_run):
    root, _ = minigrid_run
    figs = root / "figs"
    assert (figs / "s-pca.png").stat().st_size > 1000 and (figs / "s-pca.pdf").exists()
    note = json.loads((figs / "s-pca.json").read_text())
    assert note["components"] == 3 and note["max_points"] == 300
    curves = json.loads((figs / "curves-MiniGrid-Empty-5x5-v0.json").read_text())
    assert curves["y"] == "return per episode"


def test_same_recipe_gives_identical_arrays(tmp_path):
    env = resolve_env(MINIGRID, {"max_steps": 8}, MINIGRID_OBS)
    attrs = [
        collect(env, CollectConfig(n_samples=96, seed=seed, n_envs=4), tmp_path / f"{k}.zarr")
        for k, seed in enumerate((3, 3, 4))
    ]
    first, again = load_dataset(tmp_path / "0.zarr"), load_dataset(tmp_path / "1.zarr")
    for name in first.arrays:
        np.testing.assert_array_equal(first[name], again[name])
    assert attrs[0]["fingerprint"] == attrs[1]["fingerprint"] != attrs[2]["fingerprint"]


# --- CartPole from pixels ---------------------------------------------------------------------


def test_cartpole_pixels_keeps_the_vector_as_ground_truth(tmp_path):
    out = tmp_path / "cart.zarr"
    args = ["collect", "--env", "CartPole-v1", "--pixels", "--obs-size", "30x45"]
    result = invoke(*args, "--samples", 160, "--n-envs", 4, "--out", out)
    assert result.exit_code == 0, result.output
    data = load_dataset(out)
    meta = data.meta
    assert meta["obs_shape"] == [30, 45, 3] and meta["n_actions"] == 2
    assert meta["pixels"] is True and meta["obs_size"] == [30, 45]
    assert meta["state_dim"] == 4 and meta["state_source"] == "observation"
    assert meta["max_episode_steps"] == 500
    assert replay_stream(data, 0) >= 1 and replay_stream(data, 3) >= 1  # episodes of ~20 steps
    frames = data["obs"].astype(int)
    assert frames.std(axis=0).max() > 20  # the cart and the pole move in the frames
    rep_out = tmp_path / "cart.pt"
    fit = invoke("fit-repr", "--method", "sarl", "--data", out, "--epochs", 1, "--out", rep_out)
    assert fit.exit_code == 0, fit.output
    metrics = load_representation(rep_out).metadata["metrics"]
    assert np.isfinite(metrics["probe_r2"]) and "knn_cell_accuracy" not in metrics


def test_a_dict_observation_becomes_the_ground_truth_in_a_fixed_order(tmp_path):
    """dm_control's observations are Dicts of vectors: under --pixels they are flattened
    in the space's key order into the state, and the dataset names the pieces."""
    out = tmp_path / "dict.zarr"
    env = ("--env", "sarl_test_envs:DictPointGoal-v0", "--pixels")
    result = invoke("collect", *env, "--samples", 120, "--n-envs", 2, "--out", out)
    assert result.exit_code == 0, result.output
    data = load_dataset(out)
    meta = data.meta
    assert meta["state_dim"] == 5 and meta["state_source"] == "observation"
    assert meta["state_keys"] == [["position", 2], ["time", 1], ["velocity", 2]]
    states = data["state"]
    assert np.all((states[:, :2] >= 0) & (states[:, :2] <= 1))  # the dot's position first
    assert np.array_equal(np.unique(states[:, 2]), np.arange(states[:, 2].max() + 1))  # steps
    fit = invoke("fit-repr", "--data", out, "--epochs", 1, "--out", tmp_path / "r.pt")
    assert fit.exit_code == 0, fit.output
    metrics = load_representation(tmp_path / "r.pt").metadata["metrics"]
    assert {"probe_r2", "knn_mse", "gtc_mean"} <= set(metrics)


def test_full_size_render_frames_are_refused_by_fit_repr(tmp_path):
    out = tmp_path / "big.zarr"
    args = ["--env", "CartPole-v1", "--pixels", "--samples", 8, "--n-envs", 2]
    assert invoke("collect", *args, "--out", out).exit_code == 0
    assert read_metadata(out)["obs_shape"] == [400, 600, 3]
    result = invoke("fit-repr", "--data", out, "--epochs", 1, "--out", tmp_path / "x.pt")
    assert_one_line_error(result, "--obs-size")
    assert not (tmp_path / "x.pt").exists()


# --- Atari ------------------------------------------------------------------------------------


def test_atari_collect_and_one_epoch(tmp_path):
    out = tmp_path / "pong.zarr"
    args = ["collect", "--env", "ale_py:ALE/Pong-v5", "--obs-size", "52x40"]
    result = invoke(*args, "--samples", 96, "--n-envs", 2, "--out", out)
    assert result.exit_code == 0, result.output
    data = load_dataset(out)
    assert data.meta["obs_shape"] == [52, 40, 3] and data.meta["n_actions"] == 6
    assert data.meta["state_source"] == "none" and data.meta["env_kwargs"] == {}
    assert len(np.unique(data["obs"].reshape(96, -1), axis=0)) > 10  # frames change
    first = env_of(data.meta).reset(seed=data.meta["seed"])[0]
    np.testing.assert_array_equal(first, data["obs"][0])  # the same ROM, the same start
    rep_out = tmp_path / "pong.pt"
    fit = invoke("fit-repr", "--method", "jsae", "--data", out, "--epochs", 1, "--out", rep_out)
    assert fit.exit_code == 0, fit.output
    metrics = load_representation(rep_out).metadata["metrics"]
    assert np.isfinite(metrics["loss_reconstruction"]) and "probe_r2" not in metrics


# --- your own env, as the guide writes it -----------------------------------------------------


def test_the_guides_env_module_goes_through_collect_and_fit_repr(tmp_path, monkeypatch):
    section = (ROOT / "docs" / "guide" / "your-env.md").read_text()
    (snippet,) = re.findall(r"```python\n(# my_envs.py\n.*?)```", section, re.S)
    (tmp_path / "my_envs.py").write_text(snippet)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_envs", raising=False)
    out = tmp_path / "corridor.zarr"
    result = invoke("collect", "--env", "my_envs:Corridor-v0", "--samples", 200, "--out", out)
    assert result.exit_code == 0, result.output
    data = load_dataset(out)
    assert data.meta["obs_shape"] == [10, 50, 3] and data.meta["state_source"] == "info"
    assert data.meta["max_episode_steps"] == 20 and data["terminated"].any()
    np.testing.assert_array_equal(  # the red agent is where the ground truth says
        data["obs"][np.arange(200), 5, (10 * data["state"][:, 0] + 5).astype(int), 0], 255
    )
    assert replay_stream(data, 0) >= 1
    fit = invoke("fit-repr", "--data", out, "--epochs", 1, "--out", tmp_path / "c.pt")
    assert fit.exit_code == 0, fit.output
    assert "probe_r2" in load_representation(tmp_path / "c.pt").metadata["metrics"]


def test_a_sarl_env_through_a_frames_recipe(tmp_path):
    """A preset with --obs-size goes through its gymnasium view and keeps its ground truth."""
    out = tmp_path / "m.zarr"
    result = invoke("collect", "--env", "maze6", "--obs-size", 25, "--samples", 120, "--out", out)
    assert result.exit_code == 0, result.output
    data = load_dataset(out)
    assert data.meta["obs_shape"] == [25, 25, 3] and data.meta["obs_size"] == [25, 25]
    assert data.meta["state_source"] == "info" and data.meta["state_dim"] == 2
    assert data.meta["max_episode_steps"] == 100
    plain = env_of({**data.meta, "obs_size": None})
    frame, info = plain.reset(seed=data.meta["seed"])
    np.testing.assert_array_equal(resize_frame(frame, (25, 25)), data["obs"][0])
    np.testing.assert_array_equal(info["state"], data["state"][0])
    replay_stream(data, 5)
