"""Every registered sarl env passes gymnasium's checker and is deterministic under a seed."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sarl_cli  # noqa: F401
from sarl_cli.envs import resolve_env
from sarl_cli.envs.batched import BatchedEnv
from sarl_cli.envs.registry import BATCHED_FACTORIES, ENV_ENTRIES, PRESETS

SARL_IDS = sorted(env_id for env_id in gym.registry if env_id.startswith("sarl/"))


def test_registry_lists_every_entry_and_preset():
    assert SARL_IDS == sorted(entry.env_id for entry in ENV_ENTRIES)
    assert {p.env_id for p in PRESETS.values()} <= set(SARL_IDS)
    assert {"maze6", "maze14", "maze5-distractors"} <= set(PRESETS)


@pytest.mark.parametrize("env_id", SARL_IDS)
def test_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def _rollout(env_id: str, seed: int, steps: int = 60, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    frames, states, rewards = [obs], [info["state"]], []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        frames.append(obs)
        states.append(info["state"])
        rewards.append(reward)
        if terminated or truncated:
            obs, info = env.reset()
            frames.append(obs)
            states.append(info["state"])
    return np.stack(frames), np.stack(states), np.array(rewards)


@pytest.mark.parametrize("env_id", SARL_IDS)
def test_same_seed_same_rollout(env_id):
    first, second = _rollout(env_id, seed=3), _rollout(env_id, seed=3)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    other = _rollout(env_id, seed=4)
    assert not np.array_equal(first[1][:10], other[1][:10])


@pytest.mark.parametrize("env_id", SARL_IDS)
def test_observation_contract(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=0)
    side = 48 if "Robot" in env_id else 50  # the robot's camera is 48x48, as in the paper
    assert obs.shape == (side, side, 3) and obs.dtype == np.uint8
    assert info["state"].dtype == np.float32 and info["state"].ndim == 1
    assert info["goal"].shape == (2,)
    # the observation never carries the state itself: it is an image of it
    assert env.observation_space.contains(obs)


def test_time_limits_come_from_the_registry():
    for entry in ENV_ENTRIES:
        assert gym.spec(entry.env_id).max_episode_steps == entry.max_episode_steps


def test_distractor_preset_takes_distractors_and_stays_deterministic():
    frames, states, _ = _rollout("sarl/Maze5Distractors-v0", seed=1, n_distractors=3)
    assert states.shape[1] == 2 + 2 * 3
    again = _rollout("sarl/Maze5Distractors-v0", seed=1, n_distractors=3)
    np.testing.assert_array_equal(frames, again[0])


@pytest.mark.parametrize("env_id", SARL_IDS)
def test_every_batched_core_satisfies_the_batched_env_protocol(env_id):
    resolved = resolve_env(env_id)
    assert resolved.entry_point in BATCHED_FACTORIES
    batch = resolved.make_batched(3, np.random.default_rng(0))
    assert isinstance(batch, BatchedEnv)
    batch.reset()
    frames, states = batch.observe(), batch.state()
    assert frames.shape == (3, *batch.obs_shape) and frames.dtype == np.uint8
    assert states.ndim == 2 and len(states) == 3 and states.dtype == np.float32
    actions = batch.action_space.sample(np.random.default_rng(1), 3)
    assert actions.dtype == batch.action_space.dtype
    reward, terminated = batch.step(actions)
    assert reward.shape == terminated.shape == batch.reached.shape == (3,)
    assert reward.dtype == np.float32 and terminated.dtype == bool
    batch.reset(np.array([True, False, True]))
    assert batch.observe().shape == frames.shape
