"""Mobile-robot navigation (the paper's V-REP task, rebuilt on pybullet), in batched form.

:class:`BatchedRobot` steps several robots, each in its own pybullet client; ``sarl collect``
uses it directly and :mod:`sarl_cli.envs.robot_env` is the gymnasium view of one robot.

Modelling choices (SPEC §2.2; the paper leaves these open):

- **Kinematics, not wheel dynamics.** A P3-DX is velocity-controlled, so each action is a pair
  of wheel angular velocities, turned into the chassis's forward speed and yaw rate by the
  differential-drive equations (:mod:`~sarl_cli.envs.robot_drive`) and integrated exactly
  (arcs) over :data:`SUBSTEPS` substeps of one control period. pybullet supplies collision
  detection (checked at every substep, so the robot cannot tunnel through a wall) and the
  camera. This keeps an episode deterministic and fast; wheel slip and inertia are not
  modelled.
- **Reward** (paper Eq. 16): ``r_reached`` when the robot's centre comes within ``d_min`` of
  the target's centre, ``r_crashed`` when the chassis touches a wall or obstacle (both
  terminal, and checked at every substep), otherwise ``-eta * d`` with ``d`` the Euclidean
  distance to the target divided by the largest such distance in the room, so ``d`` is in
  [0, 1]. ``eta`` defaults to 0.05, so twenty steps at the far wall cost as much as a crash and
  reaching the target is always worth more than crashing.
- **The target** is a purple cylinder without collision geometry: driving into it is arrival,
  not a crash.
- **Continuous actions** (``sarl/RobotContinuous-v0``, ``n_actions`` 0): ``(v, ω)`` in
  ``[-1, 1]²`` scales robot3's forward speed and turn rate (so robot3's actions are the points
  (1, 0), (0, 1) and (0, -1) of the box), becomes wheel speeds by the inverse equations and is
  driven like a discrete action. The box's corners ask one wheel for ``FULL + TURN``
  (8.45 rad/s), which kinematics allows (no motor limit is modelled). Actions outside the box
  are clipped into it, as Gymnasium's Pendulum does.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator, Sequence

import numpy as np

from sarl_cli.actions import ActionSpace
from sarl_cli.envs.robot_config import ROOM_HALF, TARGET_RADIUS, RobotConfig
from sarl_cli.envs.robot_drive import (
    AXLE_LENGTH,
    MAX_SPEED,
    MAX_YAW_RATE,
    WHEEL_RADIUS,
    body_velocity,
    wheels_for,
)
from sarl_cli.errors import UsageError

WALL_HEIGHT = 0.5
WALL_THICKNESS = 0.05
WALL_COLORS = ((0.85, 0.25, 0.2), (0.2, 0.35, 0.85), (0.25, 0.7, 0.3), (0.9, 0.8, 0.25))
CHASSIS_HALF = (0.225, 0.19, 0.11)  # P3-DX-like 0.45 m x 0.38 m footprint
CHASSIS_LIFT = 0.06  # ground clearance of the chassis box
CAMERA_OFFSET = (0.2, 0.0, 0.32)  # from the chassis centre: front edge, above the top plate
CAMERA_SIZE = 48  # pixels per side, as in the paper
CAMERA_FOV = 60.0  # vertical field of view, degrees
CAMERA_LOOK = (1.0, 0.0, 0.2)  # a point ahead of the camera, in the robot frame
CONTROL_PERIOD = 0.2  # seconds each action is held
SUBSTEPS = 4
TARGET_HEIGHT = 0.6
TARGET_COLOR = (0.55, 0.1, 0.75)
START_CLEARANCE = 0.05  # a start pose keeps this far from every wall and obstacle


@contextlib.contextmanager
def _quiet_c_output() -> Iterator[None]:
    """Silence C-level prints (pybullet's build banner on stderr, ``argv[0]=`` on stdout),
    which would otherwise land in the middle of the CLI's output."""
    import ctypes
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            os.dup2(devnull.fileno(), 2)
            yield
            ctypes.CDLL(None).fflush(None)  # C stdio buffers when not writing to a terminal
    finally:
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


class RobotSim:
    """One room and one robot in their own headless pybullet client (every call uses it)."""

    def __init__(self, config: RobotConfig) -> None:
        with _quiet_c_output():
            import pybullet
            from pybullet_utils.bullet_client import BulletClient

            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self._p = pybullet
        self.config = config
        self.room = self._build_room()
        self.robot = self._build_robot()
        self._projection = self.client.computeProjectionMatrixFOV(CAMERA_FOV, 1.0, 0.05, 12.0)
        self.pose = np.zeros(3)  # x, y, heading

    def _build_room(self) -> int:
        c, p = self.client, self._p
        floor = c.createVisualShape(
            p.GEOM_BOX, halfExtents=[ROOM_HALF, ROOM_HALF, 0.01], rgbaColor=[0.55, 0.55, 0.55, 1]
        )
        c.createMultiBody(0, -1, floor, [0, 0, -0.01])
        target = c.createVisualShape(
            p.GEOM_CYLINDER,
            radius=TARGET_RADIUS,
            length=TARGET_HEIGHT,
            rgbaColor=[*TARGET_COLOR, 1],
        )
        c.createMultiBody(0, -1, target, [*self.config.target, TARGET_HEIGHT / 2])
        side, t, h = ROOM_HALF + WALL_THICKNESS, WALL_THICKNESS, WALL_HEIGHT / 2
        centres = [[0, side, h], [0, -side, h], [side, 0, h], [-side, 0, h]]
        halves = [[side + t, t, h], [side + t, t, h], [t, side, h], [t, side, h]]
        colors = [[*rgb, 1] for rgb in WALL_COLORS]
        for x, y, hx, hy in self.config.obstacles:
            centres.append([x, y, h])
            halves.append([hx, hy, h])
            colors.append([0.35, 0.3, 0.25, 1])
        shapes = [p.GEOM_BOX] * len(centres)
        collision = c.createCollisionShapeArray(
            shapes, halfExtents=halves, collisionFramePositions=centres
        )
        visual = c.createVisualShapeArray(
            shapes, halfExtents=halves, visualFramePositions=centres, rgbaColors=colors
        )
        return c.createMultiBody(0, collision, visual, [0, 0, 0])

    def _build_robot(self) -> int:
        """A red chassis box, two black driven wheels and a caster; one collision box."""
        c, p = self.client, self._p
        hx, hy, hz = CHASSIS_HALF
        chassis_z = CHASSIS_LIFT + hz
        collision = c.createCollisionShape(
            p.GEOM_BOX, halfExtents=[hx, hy, hz], collisionFramePosition=[0, 0, chassis_z]
        )
        wheel_turn = c.getQuaternionFromEuler([math.pi / 2, 0, 0])
        visual = c.createVisualShapeArray(
            [p.GEOM_BOX, p.GEOM_CYLINDER, p.GEOM_CYLINDER, p.GEOM_SPHERE],
            halfExtents=[[hx, hy - 0.03, hz], [0, 0, 0], [0, 0, 0], [0, 0, 0]],
            radii=[0, WHEEL_RADIUS, WHEEL_RADIUS, 0.04],
            lengths=[0, 0.05, 0.05, 0],
            visualFramePositions=[
                [0, 0, chassis_z],
                [0, AXLE_LENGTH / 2, WHEEL_RADIUS],
                [0, -AXLE_LENGTH / 2, WHEEL_RADIUS],
                [-hx + 0.05, 0, 0.04],
            ],
            visualFrameOrientations=[[0, 0, 0, 1], wheel_turn, wheel_turn, [0, 0, 0, 1]],
            rgbaColors=[[0.8, 0.1, 0.1, 1], *[[0.1, 0.1, 0.1, 1]] * 2, [0.2, 0.2, 0.2, 1]],
        )
        return c.createMultiBody(0, collision, visual, [0, 0, 0])

    def place(self, x: float, y: float, heading: float) -> None:
        self.pose = np.array([x, y, math.atan2(math.sin(heading), math.cos(heading))])
        orientation = self.client.getQuaternionFromEuler([0, 0, self.pose[2]])
        self.client.resetBasePositionAndOrientation(self.robot, [x, y, 0], orientation)

    def touching(self, clearance: float = 0.0) -> bool:
        """True when the chassis is within ``clearance`` of a wall or obstacle."""
        return bool(self.client.getClosestPoints(self.robot, self.room, clearance))

    def distance(self) -> float:
        (tx, ty), (x, y) = self.config.target, self.pose[:2]
        return math.hypot(x - tx, y - ty)

    def drive(self, left: float, right: float) -> tuple[bool, bool]:
        """Hold wheel speeds for one control period; returns (reached, crashed).

        Stops at the first substep that arrives or touches something.
        """
        speed, yaw_rate = body_velocity(left, right)
        dt = CONTROL_PERIOD / SUBSTEPS
        for _ in range(SUBSTEPS):
            x, y, heading = self.pose
            turn = yaw_rate * dt
            if abs(turn) < 1e-9:
                x += speed * dt * math.cos(heading)
                y += speed * dt * math.sin(heading)
            else:  # exact integration along the arc of radius speed / yaw_rate
                radius = speed / yaw_rate
                x += radius * (math.sin(heading + turn) - math.sin(heading))
                y -= radius * (math.cos(heading + turn) - math.cos(heading))
            self.place(x, y, heading + turn)
            if self.touching():
                return False, True
            if self.distance() <= self.config.d_min:
                return True, False
        return False, False

    def camera(self, size: int = CAMERA_SIZE) -> np.ndarray:
        """(size, size, 3) uint8 from the forward camera on the chassis's front edge."""
        eye = self._robot_to_world(CAMERA_OFFSET)
        look = self._robot_to_world(np.add(CAMERA_OFFSET, CAMERA_LOOK))
        view = self.client.computeViewMatrix(eye, look, [0, 0, 1])
        return self._render(size, view, self._projection)

    def overhead(self, size: int = 128) -> np.ndarray:
        """(size, size, 3) uint8 top-down view of the whole room, for ``render()``."""
        view = self.client.computeViewMatrix([0, 0, 9.0], [0, 0, 0], [0, 1, 0])
        projection = self.client.computeProjectionMatrixFOV(34.0, 1.0, 1.0, 12.0)
        return self._render(size, view, projection)

    def _robot_to_world(self, point: Sequence[float]) -> list[float]:
        x, y, heading = self.pose
        cos, sin = math.cos(heading), math.sin(heading)
        return [x + cos * point[0] - sin * point[1], y + sin * point[0] + cos * point[1], point[2]]

    def _render(self, size: int, view, projection) -> np.ndarray:
        _, _, rgba, _, _ = self.client.getCameraImage(
            size,
            size,
            view,
            projection,
            renderer=self._p.ER_TINY_RENDERER,
            flags=self._p.ER_NO_SEGMENTATION_MASK,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)[:, :, :3]

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.disconnect()


class BatchedRobot:
    """``n_envs`` robots, each in its own pybullet client, stepped one after another.

    pybullet holds the GIL, so threads would not run the clients in parallel; the batch exists
    so ``sarl collect`` drives every env family through one interface. All randomness (start
    poses) comes from ``rng``.

    Args:
        config: the room, actions and reward.
        n_envs: number of robots.
        rng: the generator that draws start poses.
    """

    def __init__(self, config: RobotConfig, n_envs: int, rng: np.random.Generator) -> None:
        self.config = config
        self.n_envs = n_envs
        self.rng = rng
        self.sims = [RobotSim(config) for _ in range(n_envs)]
        self.reached = np.zeros(n_envs, dtype=bool)  # which robots arrived at the last step

    @property
    def action_space(self) -> ActionSpace:
        return self.config.action_space

    @property
    def obs_shape(self) -> tuple[int, int, int]:
        return (CAMERA_SIZE, CAMERA_SIZE, 3)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Draw collision-free start poses, away from the target, where ``mask`` is True."""
        idx = range(self.n_envs) if mask is None else np.flatnonzero(mask)
        self.reached[idx] = False
        low = -ROOM_HALF + min(CHASSIS_HALF[:2])
        for i in idx:
            sim = self.sims[i]
            for _ in range(10_000):
                x, y = self.rng.uniform(low, -low, size=2)
                sim.place(x, y, self.rng.uniform(-math.pi, math.pi))
                if not sim.touching(START_CLEARANCE) and sim.distance() > 2 * self.config.d_min:
                    break
            else:
                raise UsageError("no collision-free start pose found; do obstacles fill the room?")

    def _wheel_speeds(self, actions: np.ndarray) -> np.ndarray:
        """(n_envs, 2) left and right wheel speeds of one action per robot."""
        actions, n = np.asarray(actions), self.n_envs
        if self.config.continuous:
            if actions.shape != (n, 2) or not np.isfinite(actions).all():
                raise ValueError(f"expected {n} finite (v, omega) actions, shape ({n}, 2)")
            v, omega = np.clip(actions.astype(np.float64), -1.0, 1.0).T
            return np.column_stack(wheels_for(v * MAX_SPEED, omega * MAX_YAW_RATE))
        k = self.config.n_actions
        if actions.shape != (n,) or actions.min() < 0 or actions.max() >= k:
            raise ValueError(f"expected {n} actions in [0, {k})")
        return self.config.wheel_speeds[actions]

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply one action per robot (an index, or a (v, ω) pair); returns float32 ``reward``
        and bool ``terminated`` (an arrival or a crash; :attr:`reached` tells them apart)."""
        wheels = self._wheel_speeds(actions)
        cfg = self.config
        reward = np.empty(self.n_envs, dtype=np.float32)
        terminated = np.zeros(self.n_envs, dtype=bool)
        for i, (sim, (left, right)) in enumerate(zip(self.sims, wheels, strict=True)):
            reached, crashed = sim.drive(left, right)
            self.reached[i] = reached
            terminated[i] = reached or crashed
            if reached:
                reward[i] = cfg.r_reached
            elif crashed:
                reward[i] = cfg.r_crashed
            else:
                reward[i] = -cfg.eta * sim.distance() / cfg.max_distance
        return reward, terminated

    def observe(self) -> np.ndarray:
        """(n_envs, CAMERA_SIZE, CAMERA_SIZE, 3) uint8 camera frames."""
        return np.stack([sim.camera() for sim in self.sims])

    def state(self) -> np.ndarray:
        """(n_envs, 4) float32: x, y (metres), heading (radians in [-pi, pi]), distance (m)."""
        return np.array([[*sim.pose, sim.distance()] for sim in self.sims], dtype=np.float32)

    def close(self) -> None:
        for sim in self.sims:
            sim.close()


def probe_features(states: np.ndarray) -> np.ndarray:
    """x, y, cos, sin of the heading, and distance: what a linear probe should recover (the
    heading angle itself wraps at ±pi, which no linear map can follow)."""
    heading = states[:, 2]
    return np.column_stack([states[:, :2], np.cos(heading), np.sin(heading), states[:, 3]])
