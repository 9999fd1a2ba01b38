"""The continuous-control robot (sarl/RobotContinuous-v0): (v, ω) in [-1, 1]² on robot3's arena,
camera, target and reward, through its gymnasium view and its batched core."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sarl_cli  # noqa: F401
from sarl_cli.actions import ActionSpace
from sarl_cli.envs import resolve_env
from sarl_cli.envs.registry import action_names, env_action_space
from sarl_cli.envs.robot import CONTROL_PERIOD, BatchedRobot
from sarl_cli.envs.robot_config import ROOM_HALF, RobotConfig
from sarl_cli.envs.robot_drive import (
    ACTION_SETS,
    MAX_SPEED,
    MAX_YAW_RATE,
    body_velocity,
    wheels_for,
)
from sarl_cli.envs.third_party import ObsSpec
from sarl_cli.errors import UsageError

#: robot3's actions and the points of the box that are the same motions.
SAME_MOTION = {0: (1.0, 0.0), 1: (0.0, 1.0), 2: (0.0, -1.0)}


@pytest.fixture
def pair():
    """robot3 and the continuous robot, reset with the same seed."""
    envs = gym.make("sarl/Robot3-v0"), gym.make("sarl/RobotContinuous-v0")
    for env in envs:
        env.reset(seed=0)
    yield envs
    for env in envs:
        env.close()


def test_the_env_is_a_gymnasium_box_env_passing_check_env():
    env = gym.make("sarl/RobotContinuous-v0")
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert env.observation_space == gym.spaces.Box(0, 255, (48, 48, 3), np.uint8)
    assert env.spec.max_episode_steps == gym.spec("sarl/Robot3-v0").max_episode_steps
    check_env(env.unwrapped, skip_render_check=False)
    env.close()
    assert "Box(-1, 1, (2,), float32)" in type(env.unwrapped).__doc__


def test_registry_names_its_action_space_and_dimensions():
    box = ActionSpace.box([-1, -1], [1, 1])
    assert env_action_space(resolve_env("robot-continuous")) == box
    assert env_action_space(resolve_env("robot3")) == ActionSpace.discrete(3)
    stacked = resolve_env("robot-continuous", obs=ObsSpec(frame_stack=2))
    assert env_action_space(stacked) == box and not stacked.uses_batched_core
    assert action_names("sarl/RobotContinuous-v0", box) == ["v", "omega"]
    assert action_names("MountainCarContinuous-v0", ActionSpace.box([-1], [1])) == ["a0"]
    assert action_names("sarl/Robot3-v0", 3) == ["forward", "left", "right"]
    assert action_names("CartPole-v1", ActionSpace.discrete(2)) == ["0", "1"]


def test_the_limits_are_robot3s_forward_speed_and_turn_rate():
    forward, left = ACTION_SETS[3][0][1:], ACTION_SETS[3][1][1:]
    assert MAX_SPEED == body_velocity(*forward)[0] == pytest.approx(0.5, abs=1e-3)
    assert MAX_YAW_RATE == body_velocity(*left)[1]
    assert MAX_YAW_RATE * CONTROL_PERIOD == pytest.approx(math.radians(22.5), rel=0.01)
    speeds, rates = np.linspace(-0.6, 0.6, 7), np.linspace(-2.5, 2.5, 7)
    back = body_velocity(*wheels_for(speeds, rates))  # the two equations are inverses
    np.testing.assert_allclose(back, [speeds, rates], atol=1e-12)


@pytest.mark.parametrize("index", sorted(SAME_MOTION))
def test_robot3s_actions_are_points_of_the_box(pair, index):
    """Same pose, same frame; robot3's action and its point of the box move the robot alike
    and are rewarded alike."""
    robot3, continuous = pair
    pose = (-0.4, 0.3, 0.7)
    np.testing.assert_array_equal(robot3.unwrapped.place(*pose), continuous.unwrapped.place(*pose))
    discrete = robot3.step(index)
    box = continuous.step(np.array(SAME_MOTION[index], np.float32))
    np.testing.assert_allclose(box[4]["state"], discrete[4]["state"], atol=1e-6)
    np.testing.assert_array_equal(box[0], discrete[0])  # the same camera frame
    assert box[1] == pytest.approx(discrete[1], abs=1e-7) and box[2:4] == discrete[2:4]


def test_an_action_inside_the_box_drives_an_arc(pair):
    _, env = pair
    env.unwrapped.place(0.0, 0.0, 0.0)
    v, omega = 0.6, -0.5
    *_, info = env.step(np.array([v, omega], np.float32))
    x, y, heading, _ = info["state"]
    turn = omega * MAX_YAW_RATE * CONTROL_PERIOD
    radius = v * MAX_SPEED / (omega * MAX_YAW_RATE)
    assert heading == pytest.approx(turn, abs=1e-6)
    assert x == pytest.approx(radius * math.sin(turn), abs=1e-6)
    assert y == pytest.approx(-radius * (math.cos(turn) - 1), abs=1e-6)
    assert y < 0  # clockwise: it curves to the right


def test_actions_outside_the_box_are_clipped_and_non_finite_ones_refused():
    config = RobotConfig.from_kwargs(continuous=True)
    batch = BatchedRobot(config, 2, np.random.default_rng(0))
    for sim in batch.sims:
        sim.place(0.0, 0.0, 0.0)
    batch.step(np.array([[5.0, -7.0], [1.0, -1.0]], np.float32))
    np.testing.assert_array_equal(batch.state()[0], batch.state()[1])
    with pytest.raises(ValueError, match="finite"):
        batch.step(np.array([[np.nan, 0.0], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="shape"):
        batch.step(np.array([0, 1]))
    batch.close()


def test_the_batched_core_steps_as_the_gymnasium_view_does(pair):
    _, env = pair
    rng = np.random.default_rng(3)
    batch = BatchedRobot(RobotConfig.from_kwargs(continuous=True), 3, rng)
    batch.reset()
    actions = batch.action_space.sample(rng, 3)
    states = batch.state()
    reward, terminated = batch.step(actions)
    for i in range(3):
        env.unwrapped.place(*states[i, :3].astype(np.float64))
        frame, r, term, _, info = env.step(actions[i])
        np.testing.assert_allclose(info["state"], batch.state()[i], atol=1e-5)
        assert r == pytest.approx(reward[i], abs=1e-6) and term == terminated[i]
    batch.close()


def test_driving_into_a_wall_crashes_as_robot3_does(pair):
    _, env = pair
    env.unwrapped.place(ROOM_HALF - 0.5, -1.0, 0.0)  # facing the east wall
    for _ in range(20):
        _, reward, terminated, _, info = env.step(np.array([1.0, 0.0], np.float32))
        if terminated:
            break
    assert terminated and reward == env.unwrapped.config.r_crashed and not info["is_success"]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"continuous": True, "n_actions": 3}, "n_actions=3 is for discrete robots"),
        ({"continuous": "yes"}, "continuous must be true or false"),
        ({"n_actions": 0}, "n_actions must be 3 or 8"),
    ],
)
def test_bad_kwargs_are_usage_errors(kwargs, message):
    with pytest.raises(UsageError, match=message):
        RobotConfig.from_kwargs(**kwargs)
