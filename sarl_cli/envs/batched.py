"""The batched-env interface: what every env family's core provides, stepping many at once.

``sarl collect`` and the gymnasium views (:class:`~sarl_cli.envs.batched_view.BatchedEnvView`)
use nothing else of a core, so a new env family is one class satisfying :class:`BatchedEnv`
(``BatchedMaze`` and ``BatchedRobot`` do; a test checks every registered factory).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from sarl_cli.actions import ActionSpace


@runtime_checkable
class BatchedEnv(Protocol):
    """``n_envs`` copies of one env, stepped together; all randomness comes from ``rng``.

    Attributes:
        n_envs: copies stepped together.
        rng: the generator of starts and of any other randomness (seeds a whole run).
        reached: (n_envs,) bool, which copies entered a success state at the last step.
        action_space: the actions ``step`` takes: K discrete ones (an int64 index per copy)
            or a box (a float32 vector per copy).
        obs_shape: (H, W, C) of one observation.
    """

    n_envs: int
    rng: np.random.Generator
    reached: np.ndarray

    @property
    def action_space(self) -> ActionSpace: ...

    @property
    def obs_shape(self) -> tuple[int, int, int]: ...

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Draw new starts for the copies where ``mask`` is True (all when None)."""

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One action per copy, ``(n_envs, *action_space.shape)``; returns float32 ``reward``
        and bool ``terminated``, (n_envs,)."""

    def observe(self) -> np.ndarray:
        """(n_envs, H, W, C) uint8 observations of the current states."""

    def state(self) -> np.ndarray:
        """(n_envs, state_dim) float32 ground truth of the current states."""
