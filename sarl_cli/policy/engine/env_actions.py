"""One env action as the env takes it, and as a checkpoint records it for ``--resume``.

An agent hands the engine numpy rows (:meth:`Agent.env_actions`): a scalar index for discrete
actions, a float32 vector for a box. A resumable checkpoint records the open episode's actions
as JSON, and ``--resume`` replays them to the recorded frame, so the record must give back the
exact float32 the env took: a float32 widened to a Python float is exact, and JSON writes a
float as the shortest text that reads back as the same double, which narrows back to the
same float32. No rounding happens anywhere on the way.
"""

from __future__ import annotations

import numpy as np


def env_action(row: np.ndarray) -> int | np.ndarray:
    """What ``env.step`` takes for an agent's action row: an int, or a float32 vector."""
    if np.ndim(row) == 0:
        return int(row)
    return np.array(row, np.float32)


def recorded(action: int | np.ndarray) -> int | list[float]:
    """An action :func:`env_action` gave, as JSON: the int, or the vector's exact floats."""
    if isinstance(action, int):
        return action
    return [float(v) for v in action]


def replayed(record: int | list[float]) -> int | np.ndarray:
    """The action a :func:`recorded` record stands for, bit for bit."""
    if isinstance(record, int):
        return record
    return np.array(record, np.float32)
