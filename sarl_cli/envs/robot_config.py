"""What a robot room is, as its gymnasium kwargs give it: the target, the obstacles, discrete or
continuous actions, and the reward (:mod:`sarl_cli.envs.robot` simulates it); validated once,
each bad value one line."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sarl_cli.actions import ActionSpace
from sarl_cli.envs.robot_drive import ACTION_SETS
from sarl_cli.errors import UsageError
from sarl_cli.validation import finite_float

ROOM_HALF = 2.5  # the room is 5 m x 5 m, centred on the origin
TARGET_RADIUS = 0.15


@dataclass(frozen=True)
class RobotConfig:
    """The static description of the room, robot actions and reward; see :meth:`from_kwargs`.

    ``n_actions`` is 0 for the continuous robot.
    """

    n_actions: int = 3
    target: tuple[float, float] = (1.5, 1.5)
    obstacles: tuple[tuple[float, float, float, float], ...] = ()
    d_min: float = 0.4
    r_reached: float = 1.0
    r_crashed: float = -1.0
    eta: float = 0.05
    wheel_speeds: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pairs = [(left, right) for _, left, right in ACTION_SETS.get(self.n_actions, ())]
        object.__setattr__(self, "wheel_speeds", np.array(pairs, dtype=np.float64).reshape(-1, 2))

    @property
    def continuous(self) -> bool:
        return self.n_actions == 0

    @property
    def action_space(self) -> ActionSpace:
        """K discrete actions, or the box ``[-1, 1]²`` of ``(v, ω)``."""
        if self.continuous:
            return ActionSpace.box([-1.0, -1.0], [1.0, 1.0])
        return ActionSpace.discrete(self.n_actions)

    @property
    def max_distance(self) -> float:
        """Largest distance from a point of the room to the target (the reward's normaliser)."""
        tx, ty = self.target
        return math.hypot(ROOM_HALF + abs(tx), ROOM_HALF + abs(ty))

    @classmethod
    def from_kwargs(
        cls,
        n_actions: int | None = None,
        continuous: bool = False,
        target: Sequence[float] = (1.5, 1.5),
        obstacles: Sequence[Sequence[float]] = (),
        d_min: float = 0.4,
        r_reached: float = 1.0,
        r_crashed: float = -1.0,
        eta: float = 0.05,
    ) -> RobotConfig:
        """Validate the gymnasium kwargs of ``sarl/Robot3-v0``, ``sarl/Robot8-v0`` and
        ``sarl/RobotContinuous-v0``.

        Args:
            n_actions: 3 (forward, turn left, turn right; the default) or 8 (see
                :data:`ACTION_SETS`); not with ``continuous``.
            continuous: ``(v, ω)`` actions in ``[-1, 1]²`` instead of discrete ones.
            target: the target's (x, y) in metres; the room spans [-2.5, 2.5] on both axes.
            obstacles: boxes as (x, y, half_x, half_y) in metres.
            d_min: arrival radius in metres, between the robot's and the target's centres.
            r_reached: reward on arrival.
            r_crashed: reward on touching a wall or obstacle.
            eta: scale of the distance penalty.
        """
        if not isinstance(continuous, bool):
            raise UsageError(f"continuous must be true or false, got {continuous!r}")
        if continuous and n_actions is not None:
            raise UsageError(
                f"n_actions={n_actions!r} is for discrete robots; a continuous robot's actions "
                "are (v, omega) in [-1, 1]^2"
            )
        if continuous:
            n_actions = 0
        elif n_actions is None:
            n_actions = 3
        elif type(n_actions) is not int or n_actions not in ACTION_SETS:
            raise UsageError(f"n_actions must be 3 or 8, got {n_actions!r}")
        target = _point(target, "target")
        if max(abs(v) for v in target) > ROOM_HALF - TARGET_RADIUS:
            raise UsageError(f"target {list(target)} is outside the {2 * ROOM_HALF:g} m room")
        boxes = tuple(_box(b) for b in obstacles)
        if not finite_float("d_min", d_min) > 0:
            raise UsageError(f"d_min must be positive, got {d_min!r}")
        rewards = (
            finite_float(name, value)
            for name, value in (("r_reached", r_reached), ("r_crashed", r_crashed), ("eta", eta))
        )
        return cls(n_actions, target, boxes, float(d_min), *rewards)


def _numbers(value: Sequence[float], count: int) -> tuple[float, ...]:
    """``count`` finite numbers, or a UsageError (the caller names what they describe)."""
    if isinstance(value, str | bytes) or len(value) != count:
        raise ValueError(value)
    return tuple(finite_float("coordinate", v) for v in value)


def _point(value: Sequence[float], name: str) -> tuple[float, float]:
    try:
        x, y = _numbers(value, 2)
    except (TypeError, ValueError, UsageError):
        raise UsageError(f"{name} must be an (x, y) pair of numbers, got {value!r}") from None
    return x, y


def _box(value: Sequence[float]) -> tuple[float, float, float, float]:
    try:
        x, y, hx, hy = _numbers(value, 4)
    except (TypeError, ValueError, UsageError):
        raise UsageError(f"an obstacle is (x, y, half_x, half_y), got {value!r}") from None
    if hx <= 0 or hy <= 0:
        raise UsageError(f"obstacle half sizes must be positive, got {value!r}")
    return x, y, hx, hy
