"""The robot's actions as wheel speeds, and the differential-drive equations between them.

A P3-DX is velocity-controlled: every action, discrete or continuous, ends as a pair of wheel
angular velocities held for one control period (:meth:`~sarl_cli.envs.robot.RobotSim.drive`).
Discrete actions are fixed pairs (:data:`ACTION_SETS`); a continuous action ``(v, ω)`` in
``[-1, 1]²`` scales :data:`MAX_SPEED` and :data:`MAX_YAW_RATE`, robot3's forward and turn
actions, and becomes wheel speeds by :func:`wheels_for`, the inverse of :func:`body_velocity`.
"""

from __future__ import annotations

WHEEL_RADIUS = 0.0975
AXLE_LENGTH = 0.33
FULL = 5.13  # wheel speed (rad/s) for 0.5 m/s forward
TURN = 3.32  # opposite wheel speeds that rotate the robot about 22.5 degrees per step
#: (left, right) wheel angular velocities in rad/s, and a name, per action.
ACTION_SETS: dict[int, tuple[tuple[str, float, float], ...]] = {
    3: (("forward", FULL, FULL), ("left", -TURN, TURN), ("right", TURN, -TURN)),
    8: (
        ("forward", FULL, FULL),
        ("backward", -FULL, -FULL),
        ("rotate-left", -TURN, TURN),
        ("rotate-right", TURN, -TURN),
        ("forward-left", FULL / 2, FULL),
        ("forward-right", FULL, FULL / 2),
        ("backward-left", -FULL / 2, -FULL),
        ("backward-right", -FULL, -FULL / 2),
    ),
}
#: Names of the two dimensions of a continuous action.
CONTINUOUS_ACTION_NAMES = ("v", "omega")


def body_velocity(left: float, right: float) -> tuple[float, float]:
    """(left, right) wheel angular velocities (rad/s) -> the chassis's forward speed (m/s) and
    yaw rate (rad/s, counter-clockwise): the differential-drive equations."""
    return WHEEL_RADIUS * (left + right) / 2, WHEEL_RADIUS * (right - left) / AXLE_LENGTH


def wheels_for(speed, yaw_rate):
    """The inverse of :func:`body_velocity`: the (left, right) wheel speeds that drive the
    chassis at ``speed`` and ``yaw_rate`` (floats or arrays)."""
    offset = yaw_rate * AXLE_LENGTH / 2
    return (speed - offset) / WHEEL_RADIUS, (speed + offset) / WHEEL_RADIUS


#: Forward speed (m/s) of a continuous action v = 1: robot3's forward action, 0.5 m/s.
MAX_SPEED = body_velocity(FULL, FULL)[0]
#: Yaw rate (rad/s) of a continuous action ω = 1: robot3's turn, about 22.5° per step.
MAX_YAW_RATE = body_velocity(-TURN, TURN)[1]
