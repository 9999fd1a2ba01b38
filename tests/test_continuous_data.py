"""Datasets of box actions and stacked frames (issue #26): schema v4, both collectors, the
frames recipe every later stage rebuilds, old stores, and one-line refusals."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import zarr
from cli_helpers import assert_one_line_error, invoke

from sarl_cli.actions import ActionSpace
from sarl_cli.data import load_dataset, read_metadata
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.data.schema import SCHEMA_VERSION, field_layout
from sarl_cli.envs import resolve_env
from sarl_cli.envs.maze import BatchedMaze, MazeConfig
from sarl_cli.envs.third_party import ObsSpec, make_env
from sarl_cli.errors import DatasetError, UsageError
from sarl_cli.repr.stage import env_obs

MOUNTAIN_CAR = ["--env", "MountainCarContinuous-v0", "--pixels", "--obs-size", "48"]


@pytest.fixture(scope="module")
def robot_box_store(tmp_path_factory):
    """96 transitions of the continuous robot through its batched core, as a user types it."""
    out = tmp_path_factory.mktemp("box") / "rc.zarr"
    result = invoke(
        "collect", "--env", "robot-continuous", "--samples", 96, "--n-envs", 4, "--out", out
    )
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def mountain_car_store(tmp_path_factory):
    """The issue's third-party case: MountainCarContinuous from pixels, two frames stacked."""
    out = tmp_path_factory.mktemp("mc") / "mc.zarr"
    result = invoke("collect", *MOUNTAIN_CAR, "--frame-stack", 2, "--samples", 300, "--out", out)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def robot_stack_store(tmp_path_factory):
    """The continuous robot with two frames stacked: through its gymnasium view."""
    out = tmp_path_factory.mktemp("rs") / "rs.zarr"
    args = ["--env", "robot-continuous", "--frame-stack", 2, "--samples", 64, "--n-envs", 4]
    result = invoke("collect", *args, "--out", out)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(params=["mountain_car_store", "robot_stack_store"])
def stacked_store(request):
    return request.getfixturevalue(request.param)


# --- box actions ------------------------------------------------------------------------------


def test_box_actions_round_trip_as_float32_vectors_with_their_bounds(robot_box_store):
    data = load_dataset(robot_box_store)
    meta = data.meta
    assert meta["schema_version"] == SCHEMA_VERSION  # box actions: v4 and later
    assert meta["n_actions"] == 0 and meta["frame_stack"] == 1
    assert meta["action_space"] == {"type": "box", "low": [-1.0, -1.0], "high": [1.0, 1.0]}
    assert data.action_space == ActionSpace.box([-1, -1], [1, 1])
    assert data["action"].dtype == np.float32 and data["action"].shape == (96, 2)
    layout = field_layout((48, 48, 3), 4, data.action_space)
    for name, (dtype, shape) in layout.items():
        assert data[name].shape == (96, *shape) and data[name].dtype == np.dtype(dtype)
    # the stored rows are the store's own: reading them again gives the same arrays
    group = zarr.open_group(str(robot_box_store), mode="r")
    np.testing.assert_array_equal(group["action"][:], data["action"])


def test_random_box_actions_cover_the_box(robot_box_store):
    actions = load_dataset(robot_box_store)["action"]
    assert np.all(np.abs(actions) <= 1)
    assert np.all(actions.min(axis=0) < -0.9) and np.all(actions.max(axis=0) > 0.9)
    quadrants = np.unique(np.sign(actions), axis=0)
    assert len(quadrants) == 4  # every sign pair of (v, omega)
    # uniform: about a quarter in each quadrant, mean near the box's centre
    assert np.all(np.abs(actions.mean(axis=0)) < 0.2)


def test_same_seed_gives_identical_box_datasets(robot_box_store, tmp_path):
    env = resolve_env("robot-continuous")
    attrs = [
        collect(env, CollectConfig(n_samples=96, seed=seed, n_envs=4), tmp_path / f"{k}.zarr")
        for k, seed in enumerate((0, 1))
    ]
    first, again = load_dataset(robot_box_store), load_dataset(tmp_path / "0.zarr")
    for name in first.arrays:
        np.testing.assert_array_equal(first[name], again[name])
    assert attrs[0]["fingerprint"] == first.meta["fingerprint"] != attrs[1]["fingerprint"]


def test_box_bounds_are_fingerprinted_and_actions_checked(robot_box_store, tmp_path):
    store = tmp_path / "edited.zarr"
    shutil.copytree(robot_box_store, store)
    group = zarr.open_group(str(store), mode="r+")
    group.attrs["action_space"] = {"type": "box", "low": [-2.0, -2.0], "high": [2.0, 2.0]}
    with pytest.raises(DatasetError, match="fingerprint"):
        load_dataset(store)
    group.attrs["action_space"] = read_metadata(robot_box_store)["action_space"]
    group["action"][3] = [1.5, 0.0]  # outside the box
    with pytest.raises(DatasetError, match="not all finite and within a box of 2 floats"):
        load_dataset(store, verify=False)
    group.attrs["n_actions"] = 2  # a discrete count beside a box
    with pytest.raises(DatasetError, match="'n_actions' is 2, but 'action_space' is a box"):
        read_metadata(store)


def test_float64_bounds_keep_float32_samples_inside():
    space = ActionSpace.box([-0.1, 0.3], [0.1, 0.7])  # no float32 equals 0.1, 0.3 or 0.7
    assert all(np.float32(v) == v for v in (*space.low, *space.high))
    samples = space.sample(np.random.default_rng(0), 100_000)
    assert samples.dtype == np.float32 and space.contains(samples)
    assert space.contains(space.clip(np.array([[5.0, -5.0]])))


# --- the vector-env path: MountainCarContinuous from pixels, the robot, stacked ---------------


def test_mountain_car_pixels_with_stacked_frames(mountain_car_store):
    data = load_dataset(mountain_car_store)
    meta = data.meta
    assert meta["obs_shape"] == [48, 48, 6] and meta["frame_stack"] == 2
    assert meta["action_space"] == {"type": "box", "low": [-1.0], "high": [1.0]}
    assert data["action"].shape == (300, 1) and data["action"].dtype == np.float32
    assert meta["state_dim"] == 2 and meta["state_source"] == "observation"
    # later stages rebuild the env from the recipe the representation records
    recipe = env_obs(meta)
    assert recipe["frame_stack"] == 2 and recipe["pixels"] is True
    env = make_env(meta["env_id"], meta["env_kwargs"], ObsSpec.from_attrs(recipe))
    assert env.observation_space.shape == (48, 48, 6)
    # ... and stepping it with the stored actions replays stream 0 frame for frame
    obs, _ = env.reset(seed=meta["seed"])
    for row in range(0, len(data), meta["n_envs"]):
        np.testing.assert_array_equal(data["obs"][row], obs)
        obs, reward, *_ = env.step(data["action"][row])
        np.testing.assert_array_equal(data["next_obs"][row], obs)
        assert data["reward"][row] == np.float32(reward)


def test_stacks_hold_the_last_two_frames_oldest_first(stacked_store):
    data = load_dataset(stacked_store)
    assert data.meta["frame_stack"] == 2 and data["obs"].shape[1:] == (48, 48, 6)
    assert data.action_space.dim == data["action"].shape[1] and data.meta["state_dim"] > 0
    first = data["obs"][: data.meta["n_envs"]]  # each stream's first frame, after its reset
    np.testing.assert_array_equal(first[..., :3], first[..., 3:])
    # one step on, the older slot is the frame before, the newer one the frame after
    np.testing.assert_array_equal(data["next_obs"][..., :3], data["obs"][..., 3:])
    moved = np.abs(data["next_obs"][..., 3:].astype(int) - data["obs"][..., 3:]).sum()
    assert moved > 0  # the car or the robot moves between the two frames of a stack


# --- frame stacking on a sarl env --------------------------------------------------------------


def test_frame_stack_on_a_maze_stacks_renders_of_the_ground_truth(tmp_path):
    out = tmp_path / "m.zarr"
    args = ["--env", "sarl/Maze-v0", "--env-kwarg", "size=3", "--samples", 240, "--n-envs", 4]
    result = invoke("collect", *args, "--frame-stack", 3, "--out", out)
    assert result.exit_code == 0, result.output
    data = load_dataset(out)
    assert data.meta["obs_shape"] == [50, 50, 9] and data.meta["frame_stack"] == 3
    assert data.action_space == ActionSpace.discrete(4) and data["action"].dtype == np.int64
    # the newest slot is the current frame: a render of the stored ground truth
    config = MazeConfig.from_kwargs(**data.meta["env_kwargs"])
    maze = BatchedMaze(config, len(data), np.random.default_rng(0))
    maze.agent[:] = data["state"].astype(int)
    np.testing.assert_array_equal(data["obs"][..., 6:], maze.observe())
    maze.agent[:] = data["next_state"].astype(int)
    np.testing.assert_array_equal(data["next_obs"][..., 6:], maze.observe())
    # every step shifts the stack by one frame
    np.testing.assert_array_equal(data["next_obs"][..., :6], data["obs"][..., 3:])
    # after every reset (an episode's first row) the first frame fills all three slots
    starts = np.unique(data["episode"], return_index=True)[1]
    assert len(starts) > 4  # episodes of the 3x3 maze end and restart mid-collection
    for slot in (0, 3):
        np.testing.assert_array_equal(
            data["obs"][starts][..., slot : slot + 3], data["obs"][starts][..., 6:]
        )


def test_a_stack_of_one_frame_is_the_plain_dataset(tmp_path, maze6_store):
    path, attrs = maze6_store
    assert attrs["frame_stack"] == 1 and attrs["action_space"] == {"type": "discrete", "n": 4}
    out = tmp_path / "k1.zarr"
    result = invoke("collect", "--frame-stack", 1, "--samples", 600, "--n-envs", 8, "--out", out)
    assert result.exit_code == 0, result.output
    assert read_metadata(out)["fingerprint"] == attrs["fingerprint"]  # the batched core, as before


# --- old stores ----------------------------------------------------------------------------------


def test_v3_stores_read_as_discrete_v4_with_one_frame(maze6_store, tmp_path):
    store = tmp_path / "v3.zarr"
    shutil.copytree(maze6_store[0], store)
    group = zarr.open_group(str(store), mode="r+")
    for name in ("action_space", "frame_stack"):
        del group.attrs[name]
    group.attrs["schema_version"] = 3
    data = load_dataset(store)  # the fingerprint still verifies
    assert data.meta["action_space"] == {"type": "discrete", "n": 4}
    assert data.meta["frame_stack"] == 1 and data.action_space == ActionSpace.discrete(4)
    assert ObsSpec.from_attrs(data.meta).is_plain
    group.attrs["frame_stack"] = 2  # a v4 attribute edited in: the fingerprint sees it
    with pytest.raises(DatasetError, match="fingerprint"):
        load_dataset(store)


# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--env", "sarl_test_envs:MultiDiscreteActions-v0"], "action space MultiDiscrete"),
        (["--env", "sarl_test_envs:UnboundedBoxActions-v0"], "bounds must be finite"),
        (["--env", "sarl_test_envs:HalfBoundedBoxActions-v0"], "bounds must be finite"),
        (["--env", "sarl_test_envs:ImageActions-v0"], "flat Box of floats"),
        (["--env", "sarl_test_envs:IntegerBoxActions-v0"], "flat Box of floats"),
        (["--frame-stack", "0"], "--frame-stack must be positive, got 0"),
        (["--frame-stack", "-2"], "--frame-stack must be positive"),
        ([*MOUNTAIN_CAR, "--frame-stack", "0"], "--frame-stack must be positive"),
        (["--env", "robot-continuous", "--env-kwarg", "n_actions=3"], "n_actions=3 is for"),
        (["--env", "robot3", "--env-kwarg", "continuous=true"], "n_actions=3 is for"),
        (["--env", "robot-continuous", "--env-kwarg", "continuous=yes"], "true or false"),
    ],
)
def test_bad_box_and_stack_input_is_one_line_and_writes_nothing(tmp_path, args, fragment):
    out = tmp_path / "bad.zarr"
    assert_one_line_error(invoke("collect", "--samples", 20, "--out", out, *args), fragment)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_obs_spec_refuses_a_bad_stack_in_code_too():
    for k in (0, 1.5, True):
        with pytest.raises(UsageError, match="--frame-stack"):
            ObsSpec(frame_stack=k)
