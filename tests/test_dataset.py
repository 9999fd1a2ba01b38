"""Dataset stores: round trip, determinism, the transition contract and schema validation."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import zarr

from sarl_cli.console import StageProgress
from sarl_cli.data import load_dataset, read_metadata
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.data.schema import SCHEMA_VERSION, field_layout
from sarl_cli.envs import resolve_env
from sarl_cli.envs.maze import BatchedMaze, MazeConfig
from sarl_cli.errors import DatasetError, OutputExistsError, UsageError


def test_round_trip_shapes_dtypes_and_metadata(maze6_store):
    path, attrs = maze6_store
    data = load_dataset(path)
    assert len(data) == 600
    for name, (dtype, shape) in field_layout((50, 50, 3), 2).items():
        assert data[name].shape == (600, *shape) and data[name].dtype == np.dtype(dtype)
    assert data.meta == attrs
    assert attrs["complete"] is True and attrs["schema_version"] == SCHEMA_VERSION
    assert attrs["env_id"] == "sarl/Maze6-v0" and attrs["env_kwargs"]["size"] == 6
    assert attrs["n_episodes"] == len(np.unique(data["episode"]))


def test_transitions_are_consistent(maze6_store):
    data = load_dataset(maze6_store[0])
    n_envs = data.meta["n_envs"]
    config = MazeConfig.from_kwargs(**data.meta["env_kwargs"])
    done = data["terminated"] | data["truncated"]
    # rows are step-major: the next row of the same stream is n_envs further on
    cont = np.flatnonzero(~done[:-n_envs])
    np.testing.assert_array_equal(data["next_obs"][cont], data["obs"][cont + n_envs])
    np.testing.assert_array_equal(data["next_state"][cont], data["state"][cont + n_envs])
    np.testing.assert_array_equal(data["episode"][cont], data["episode"][cont + n_envs])
    # a terminal next_obs is the true last frame: the agent on the goal, with r_reached
    term = data["terminated"]
    assert term.any()
    np.testing.assert_array_equal(data["next_state"][term], np.tile(config.goal, (term.sum(), 1)))
    assert np.all(data["reward"][term] == config.r_reached)
    assert np.all(data["reward"][~term] < 0)
    # frames are renders of the stored ground truth
    maze = BatchedMaze(config, len(data), np.random.default_rng(0))
    maze.agent[:] = data["next_state"].astype(int)
    np.testing.assert_array_equal(maze.observe(), data["next_obs"])
    # moves are single steps
    step = np.abs(data["next_state"] - data["state"]).sum(axis=1)
    assert set(np.unique(step)) <= {0.0, 1.0}


def test_truncation_follows_the_time_limit(tmp_path):
    env = resolve_env("maze6")
    env = type(env)(**{**env.__dict__, "max_episode_steps": 3})
    collect(env, CollectConfig(n_samples=64, seed=1, n_envs=4), tmp_path / "t.zarr")
    data = load_dataset(tmp_path / "t.zarr")
    lengths = np.bincount(data["episode"])
    assert lengths.max() <= 3
    assert np.all(data["truncated"] <= ~data["terminated"])
    assert data["truncated"].sum() > 0


def test_same_seed_gives_identical_arrays(tmp_path, maze6_store):
    path, attrs = maze6_store
    collect(resolve_env("maze6"), CollectConfig(n_samples=600, seed=0, n_envs=8), tmp_path / "a")
    first, again = load_dataset(path), load_dataset(tmp_path / "a")
    for name in first.arrays:
        np.testing.assert_array_equal(first[name], again[name])
    assert again.meta["fingerprint"] == attrs["fingerprint"]
    collect(resolve_env("maze6"), CollectConfig(n_samples=600, seed=1, n_envs=8), tmp_path / "b")
    assert read_metadata(tmp_path / "b")["fingerprint"] != attrs["fingerprint"]


#: Fingerprints of preset recipes written by sarl before schema v3 (same env, seed, size and
#: n_envs): the frames recipe that v3 added, and v4's box actions and frame stacking, leave
#: sarl's own datasets exactly as they were (robot8's was written by v3, before v4).
V2_FINGERPRINTS = {
    ("maze6", None, 600, 0, 8): "dd0569c1bc8f375cd39f260d20fd6c5b9529f243e13a07b8aaac9d3c67fdc02c",
    ("maze5-distractors", (("n_distractors", 2),), 300, 1, 4): (
        "27682cd0812071c008c4388edc426c85568ce6ce531ecbf3f98f99aac3cc57e2"
    ),
    ("robot3", None, 64, 0, 4): "7a8cb55ffee64b37a4c30f5f257fcb0faa3ef84899a4561652654d0958737589",
    ("robot8", None, 96, 1, 3): "7885d270c987a5e5eee1becb26b7b37910da6e92f67987ec02d9f2a80ee3406d",
}


@pytest.mark.parametrize("recipe", list(V2_FINGERPRINTS), ids=lambda r: r[0] if r else "")
def test_preset_fingerprints_are_those_of_schema_v2(recipe, tmp_path, maze6_store):
    name, kwargs, samples, seed, n_envs = recipe
    if name == "maze6":
        attrs = maze6_store[1]
    else:
        env = resolve_env(name, dict(kwargs or ()))
        config = CollectConfig(n_samples=samples, seed=seed, n_envs=n_envs)
        attrs = collect(env, config, tmp_path / "p.zarr")
    assert attrs["fingerprint"] == "sha256:" + V2_FINGERPRINTS[recipe]
    assert attrs["wrappers"] == [] and attrs["pixels"] is False and attrs["obs_size"] is None
    assert attrs["state_source"] == "info" and attrs["frame_stack"] == 1


def test_v2_stores_read_as_plain_v3_and_v1_is_refused(store_copy):
    group = zarr.open_group(str(store_copy), mode="r+")
    del group.attrs["action_repeat"]
    group.attrs["schema_version"] = 4
    assert load_dataset(store_copy).meta["action_repeat"] == 1  # a v4 store: one step an action
    for name in ("wrappers", "pixels", "obs_size", "state_source", "frame_stack", "action_space"):
        del group.attrs[name]
    group.attrs["schema_version"] = 2
    data = load_dataset(store_copy)  # the fingerprint still verifies
    assert data.meta["wrappers"] == [] and data.meta["state_source"] == "info"
    assert data.meta["action_space"] == {"type": "discrete", "n": 4}
    group.attrs["pixels"] = True  # a v3 attribute edited in: the fingerprint sees it
    with pytest.raises(DatasetError, match="fingerprint"):
        load_dataset(store_copy)
    group.attrs["schema_version"] = 1
    with pytest.raises(DatasetError, match="old dataset schema v1; collect it again"):
        read_metadata(store_copy)


def test_distractor_dataset_stores_distractor_state(tmp_path):
    env = resolve_env("maze5-distractors", {"n_distractors": 2})
    attrs = collect(env, CollectConfig(n_samples=100, seed=0, n_envs=4), tmp_path / "d.zarr")
    assert attrs["state_dim"] == 6 and attrs["env_kwargs"]["n_distractors"] == 2
    assert load_dataset(tmp_path / "d.zarr")["state"].shape == (100, 6)


def test_sizes_not_a_multiple_of_the_batch_or_chunk(tmp_path):
    attrs = collect(resolve_env("maze6"), CollectConfig(n_samples=1031, n_envs=7), tmp_path / "x")
    assert attrs["n_transitions"] == 1031
    assert len(load_dataset(tmp_path / "x")) == 1031


@pytest.fixture
def store_copy(maze6_store, tmp_path):
    copy = tmp_path / "copy.zarr"
    shutil.copytree(maze6_store[0], copy)
    return copy


@pytest.mark.parametrize(
    ("attr", "value", "message"),
    [
        ("schema", "something.else", "not a sarl dataset"),
        ("schema_version", SCHEMA_VERSION + 1, "newer than this sarl reads"),
        ("schema_version", "1", "integer schema_version"),
        ("complete", False, "incomplete"),
    ],
)
def test_bad_attributes_are_refused(store_copy, attr, value, message):
    zarr.open_group(str(store_copy), mode="r+").attrs[attr] = value
    with pytest.raises(DatasetError, match=message):
        load_dataset(store_copy)


def test_missing_attribute_array_and_tampered_content(store_copy):
    group = zarr.open_group(str(store_copy), mode="r+")
    group["reward"][:5] = 7.0
    with pytest.raises(DatasetError, match="fingerprint"):
        load_dataset(store_copy)
    shutil.rmtree(store_copy / "next_obs")
    with pytest.raises(DatasetError, match="missing"):
        load_dataset(store_copy)
    del group.attrs["seed"]
    with pytest.raises(DatasetError, match="lacks required attributes: seed"):
        read_metadata(store_copy)


def test_missing_and_non_store_paths(tmp_path):
    with pytest.raises(DatasetError, match="no dataset"):
        load_dataset(tmp_path / "nothing.zarr")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "file.txt").write_text("hello")
    with pytest.raises(DatasetError):
        load_dataset(tmp_path / "junk")


def test_existing_output_is_kept_without_force(maze6_store, tmp_path):
    out = tmp_path / "keep.zarr"
    collect(resolve_env("maze6"), CollectConfig(n_samples=50, seed=0, n_envs=5), out)
    before = read_metadata(out)["fingerprint"]
    with pytest.raises(OutputExistsError):
        collect(resolve_env("maze6"), CollectConfig(n_samples=60, seed=1, n_envs=5), out)
    assert read_metadata(out)["fingerprint"] == before
    collect(resolve_env("maze6"), CollectConfig(n_samples=60, seed=1, n_envs=5), out, force=True)
    assert read_metadata(out)["n_transitions"] == 60


def test_non_positive_samples(tmp_path):
    with pytest.raises(UsageError):
        collect(resolve_env("maze6"), CollectConfig(n_samples=0), tmp_path / "z")
    assert not (tmp_path / "z").exists()


class _Interrupt(Exception):
    pass


def _interrupt_after(rows: int) -> StageProgress:
    """Progress that presses Ctrl-C once ``rows`` rows are written."""
    seen = [0]

    def advance(k: int) -> None:
        seen[0] += k
        if seen[0] >= rows:
            raise KeyboardInterrupt

    return StageProgress(advance=advance)


def test_interrupted_collect_leaves_no_complete_store(tmp_path):
    out = tmp_path / "cut.zarr"
    with pytest.raises(KeyboardInterrupt):
        collect(
            resolve_env("maze6"), CollectConfig(3000, n_envs=8), out, False, _interrupt_after(2100)
        )
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # the temporary store is gone too


def test_interrupted_forced_collect_keeps_the_old_store(tmp_path):
    out = tmp_path / "old.zarr"
    collect(resolve_env("maze6"), CollectConfig(200, n_envs=8), out)
    before = read_metadata(out)["fingerprint"]
    with pytest.raises(KeyboardInterrupt):
        collect(
            resolve_env("maze6"), CollectConfig(3000, seed=3), out, True, _interrupt_after(1500)
        )
    assert load_dataset(out).meta["fingerprint"] == before
    assert [p.name for p in tmp_path.iterdir()] == ["old.zarr"]


def test_a_killed_collect_leftover_never_reads_as_complete(tmp_path):
    # what a SIGKILL leaves: the temporary store with arrays but no finalised attributes
    out = tmp_path / "killed.zarr"
    group = zarr.open_group(str(out), mode="w", zarr_format=3)
    group.create_array("obs", shape=(10, 50, 50, 3), dtype="uint8")
    with pytest.raises(DatasetError, match="not a sarl dataset"):
        load_dataset(out)
