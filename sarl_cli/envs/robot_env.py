"""The gymnasium view of one mobile robot: a thin wrapper over a one-robot :class:`BatchedRobot`."""

from __future__ import annotations

from typing import Any

import numpy as np

from sarl_cli.envs.batched_view import BatchedEnvView
from sarl_cli.envs.robot import BatchedRobot
from sarl_cli.envs.robot_config import RobotConfig


class RobotEnv(BatchedEnvView):
    """Drive a differential-drive robot to a purple target, seeing only its onboard camera.

    ## Description
    The paper's mobile-robot navigation task (Botteghi et al. 2021, §5.2), rebuilt on pybullet
    (headless, one client per env). A 5 m × 5 m room with four differently coloured walls, a
    fixed purple cylinder as target, optional box obstacles, and a Pioneer P3-DX-like robot
    (0.45 m × 0.38 m chassis, two driven wheels 0.33 m apart, a caster) built from primitive
    shapes. The robot's motion is differential-drive kinematics, integrated over 4 substeps
    of a 0.2 s control period; see :mod:`sarl_cli.envs.robot` for why.

    ## Action Space
    Each action holds a (left, right) wheel angular-velocity pair for one control period.
    ``Discrete(3)`` (``sarl/Robot3-v0``): 0 forward (0.5 m/s), 1 turn left, 2 turn right (in
    place, about 22.5° per step). ``Discrete(8)`` (``sarl/Robot8-v0``): 0 forward, 1 backward,
    2 rotate left, 3 rotate right, 4 forward-left, 5 forward-right, 6 backward-left,
    7 backward-right (arcs with one wheel at half speed).
    ``Box(-1, 1, (2,), float32)`` (``sarl/RobotContinuous-v0``): ``(v, ω)``, the forward speed
    as a fraction of 0.5 m/s (robot3's forward) and the yaw rate as a fraction of 1.96 rad/s
    (robot3's turn, counter-clockwise positive), turned into wheel speeds by the inverse
    differential-drive equations; values outside the box are clipped into it.

    ## Observation Space
    ``Box(0, 255, (48, 48, 3), uint8)``: the forward camera (60° field of view, mounted on
    the chassis's front edge 0.32 m above the floor, looking slightly down), rendered with
    pybullet's TinyRenderer.

    ## Rewards
    ``r_reached`` (1.0) when the robot's centre is within ``d_min`` (0.4 m) of the target's,
    ``r_crashed`` (-1.0) when the chassis touches a wall or obstacle, otherwise ``-eta * d``
    with ``eta`` 0.05 and ``d`` the distance to the target divided by the largest distance in
    the room (so ``d`` is in [0, 1]).

    ## Starting State
    A uniformly random position and heading, at least 5 cm from every wall and obstacle and
    farther than ``2 * d_min`` from the target.

    ## Episode End
    Terminates on arrival or on a crash; truncation comes from the registered time limit.

    ## Info
    ``info["state"]`` float32 (x, y, heading, distance to the target); ``info["goal"]`` the
    target's (x, y); ``info["is_success"]`` True on the step that arrives (a crash also
    terminates, with ``is_success`` False).

    ## Arguments
    ``n_actions`` (3 or 8), ``continuous`` (True: the box of ``(v, ω)``; not with
    ``n_actions``), ``target`` (x, y), ``obstacles`` (a list of (x, y, half_x, half_y)
    boxes), ``d_min``, ``r_reached``, ``r_crashed``, ``eta``; see
    :meth:`RobotConfig.from_kwargs`. ``render_mode="rgb_array"`` renders a 128×128 top-down view.

    ## Version History
    - v0: initial version (``sarl/RobotContinuous-v0``, the continuous robot, added later
      with the same arena, camera, target and reward).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self.config = RobotConfig.from_kwargs(**kwargs)
        self._robot = BatchedRobot(self.config, 1, np.random.default_rng())
        super().__init__(self._robot, self.config.target, render_mode)

    def render(self) -> np.ndarray:
        return self._robot.sims[0].overhead()

    def place(self, x: float, y: float, heading: float) -> np.ndarray:
        """Put the robot at a pose (for tests and demos); returns the camera frame there."""
        self._robot.sims[0].place(x, y, heading)
        return self._robot.observe()[0]

    def close(self) -> None:
        self._robot.close()
