"""The pybullet robot: kinematics, the paper's reward cases (Eq. 16), starts and the camera."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import sarl_cli  # noqa: F401
from sarl_cli.envs.robot import CONTROL_PERIOD, START_CLEARANCE, BatchedRobot, probe_features
from sarl_cli.envs.robot_config import ROOM_HALF, RobotConfig
from sarl_cli.errors import UsageError

FORWARD, LEFT = 0, 1


@pytest.fixture
def robot3():
    env = gym.make("sarl/Robot3-v0")
    env.reset(seed=0)
    yield env
    env.close()


def purple_pixels(frame: np.ndarray) -> int:
    r, g, b = (frame[..., k].astype(int) for k in range(3))
    return int(((r > 1.5 * g) & (b > 1.5 * g) & (b > 60)).sum())


def test_forward_moves_along_the_heading_and_turns_stay_in_place(robot3):
    robot3.unwrapped.place(0.0, 0.0, math.pi / 2)
    *_, info = robot3.step(FORWARD)
    x, y, heading, _ = info["state"]
    assert x == pytest.approx(0.0, abs=1e-6)
    assert y == pytest.approx(0.5 * CONTROL_PERIOD, rel=1e-2)  # 0.5 m/s for one period
    *_, info = robot3.step(LEFT)
    np.testing.assert_allclose(info["state"][:2], [x, y], atol=1e-6)
    assert info["state"][2] - heading == pytest.approx(math.radians(22.5), rel=0.05)


def test_robot8_backward_undoes_forward():
    env = gym.make("sarl/Robot8-v0")
    env.reset(seed=0)
    env.unwrapped.place(-1.0, 0.5, 0.3)
    env.step(0)
    *_, info = env.step(1)
    np.testing.assert_allclose(info["state"][:3], [-1.0, 0.5, 0.3], atol=1e-5)
    env.close()


def test_driving_into_a_wall_crashes_and_terminates(robot3):
    robot3.unwrapped.place(ROOM_HALF - 0.5, -1.0, 0.0)  # facing the east wall
    cfg = robot3.unwrapped.config
    for _ in range(20):
        _, reward, terminated, _, info = robot3.step(FORWARD)
        if terminated:
            break
    assert terminated and reward == cfg.r_crashed and not info["is_success"]
    # stopped at the first touching substep: the chassis front (0.225 m) is at the wall
    assert ROOM_HALF - 0.25 < info["state"][0] < ROOM_HALF - 0.2


def test_an_obstacle_is_a_crash_too():
    env = gym.make("sarl/Robot3-v0", obstacles=[[0.0, 0.0, 0.2, 0.2]])
    env.reset(seed=0)
    env.unwrapped.place(-1.0, 0.0, 0.0)
    rewards = [env.step(FORWARD)[1] for _ in range(6)]
    assert rewards[-1] == env.unwrapped.config.r_crashed
    env.close()


def test_driving_to_the_target_arrives(robot3):
    cfg = robot3.unwrapped.config
    tx, ty = cfg.target
    robot3.unwrapped.place(tx - 1.0, ty, 0.0)  # 1 m west of the target, facing it
    rewards = []
    for _ in range(20):
        _, reward, terminated, _, info = robot3.step(FORWARD)
        rewards.append(reward)
        if terminated:
            break
    assert terminated and rewards[-1] == cfg.r_reached and info["is_success"]
    assert info["state"][3] <= cfg.d_min
    # before arriving, the reward is the normalised distance penalty and grows as it nears
    assert all(-cfg.eta <= r < 0 for r in rewards[:-1]) and np.all(np.diff(rewards[:-1]) > 0)


def test_the_camera_sees_the_target_only_when_facing_it(robot3):
    tx, ty = robot3.unwrapped.config.target
    facing = robot3.unwrapped.place(0.0, 0.0, math.atan2(ty, tx))
    away = robot3.unwrapped.place(0.0, 0.0, math.atan2(ty, tx) + math.pi)
    assert purple_pixels(facing) > 20
    assert purple_pixels(away) == 0
    closer = robot3.unwrapped.place(tx / 2, ty / 2, math.atan2(ty, tx))
    assert purple_pixels(closer) > purple_pixels(facing)  # the target looms as it nears


def test_starts_are_collision_free_and_away_from_the_target():
    config = RobotConfig.from_kwargs(obstacles=[[0.0, 0.0, 0.6, 0.6]])
    batch = BatchedRobot(config, 16, np.random.default_rng(0))
    for _ in range(4):
        batch.reset()
        for sim in batch.sims:
            assert not sim.touching(START_CLEARANCE)
            assert sim.distance() > 2 * config.d_min
    states = batch.state()
    assert np.all(np.abs(states[:, :2]) < ROOM_HALF) and len(np.unique(states[:, 0])) == 16
    batch.close()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_actions": 4}, "n_actions must be 3 or 8"),
        ({"target": [9.0, 0.0]}, "outside"),
        ({"obstacles": [[0, 0, -1, 1]]}, "half sizes"),
        ({"d_min": 0}, "d_min"),
    ],
)
def test_bad_kwargs_are_usage_errors(kwargs, message):
    with pytest.raises(UsageError, match=message):
        RobotConfig.from_kwargs(**kwargs)


def test_probe_features_unwrap_the_heading():
    states = np.array([[1.0, 2.0, math.pi, 3.0], [0.0, 0.0, -math.pi / 2, 1.0]], np.float32)
    np.testing.assert_allclose(
        probe_features(states), [[1, 2, -1, 0, 3], [0, 0, 0, -1, 1]], atol=1e-6
    )
