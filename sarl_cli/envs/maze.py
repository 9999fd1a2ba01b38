"""Grid mazes (the paper's grid-world), implemented once in batched form.

:class:`BatchedMaze` steps many mazes together with array operations; ``sarl collect`` uses it
directly and the gymnasium class in :mod:`sarl_cli.envs.maze_env` is a one-maze view of it.

Conventions (SPEC §2.1):

- cells are ``(row, col)`` with row 0 at the top; the grid is bounded (moving off it, or into a
  ``#`` cell, leaves the agent in place);
- actions 0-3 are N, E, S, W; with 8 actions, 4-7 are NE, SE, SW, NW. A diagonal move only
  checks its destination cell (it may pass between two walls that touch at a corner);
- the reward is computed after the move: ``r_reached`` on entering the goal (terminal), else
  ``-eta * d`` with ``d`` the Manhattan distance from the new cell to the goal divided by the
  largest such distance over free cells, so ``d`` lies in [0, 1]. The paper says the distance
  is "normalized over the number of cells"; sarl keeps the largest distance as the normaliser
  (it puts every maze's penalty on the same [0, eta] scale, whatever its size or walls), and
  :meth:`MazeConfig.paper_eta` gives the eta of the paper's form, ``-eta' * manhattan /
  free cells``, that the same rewards equal (open rooms: eta' = eta * N^2 / (2N - 2), 3.6 eta
  on maze6, 7.5 eta on maze14);
- distractors take one uniformly random step among {stay, N, E, S, W} every env step (a blocked
  step stays) and never affect the agent or the reward.
"""

from __future__ import annotations

import numpy as np

from sarl_cli.actions import ActionSpace
from sarl_cli.envs.maze_config import DISTRACTOR_MOVES, MOVES, MazeConfig
from sarl_cli.envs.maze_render import MazeRenderer


class BatchedMaze:
    """``n_envs`` copies of one maze, stepped together.

    All randomness (starts, distractor moves) comes from ``rng``, so a seeded generator makes a
    run reproducible. Observations are rendered by :class:`~sarl_cli.envs.maze_render.MazeRenderer`.

    Args:
        config: the maze.
        n_envs: number of mazes stepped together.
        rng: the generator that draws starts and distractor moves.
    """

    def __init__(self, config: MazeConfig, n_envs: int, rng: np.random.Generator) -> None:
        self.config = config
        self.n_envs = n_envs
        self.rng = rng
        self.renderer = MazeRenderer(config)
        self._free = config.free_cells
        self._goal = np.array(config.goal)
        self._max_distance = config.max_distance  # derived from the walls: computed once
        self._starts = self._free[~np.all(self._free == self._goal, axis=1)]
        self._moves = MOVES[: config.n_actions]
        self.agent = np.zeros((n_envs, 2), dtype=np.int64)
        self.reached = np.zeros(n_envs, dtype=bool)  # which mazes entered the goal last step
        self.distractors = np.zeros((n_envs, config.n_distractors, 2), dtype=np.int64)

    @property
    def n_actions(self) -> int:
        return self.config.n_actions

    @property
    def action_space(self) -> ActionSpace:
        return ActionSpace.discrete(self.config.n_actions)

    @property
    def obs_shape(self) -> tuple[int, int, int]:
        return self.renderer.obs_shape

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Draw new starts for the mazes where ``mask`` is True (all when None)."""
        idx = np.arange(self.n_envs) if mask is None else np.flatnonzero(mask)
        self.reached[idx] = False
        self.agent[idx] = self._starts[self.rng.integers(len(self._starts), size=len(idx))]
        if self.config.n_distractors:
            picks = self.rng.integers(len(self._free), size=(len(idx), self.config.n_distractors))
            self.distractors[idx] = self._free[picks]

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply one action per maze; returns float32 ``reward`` and bool ``terminated``."""
        actions = np.asarray(actions)
        if actions.shape != (self.n_envs,) or actions.min() < 0 or actions.max() >= self.n_actions:
            raise ValueError(f"expected {self.n_envs} actions in [0, {self.n_actions})")
        self.agent = self._blocked_move(self.agent, self._moves[actions])
        if self.config.n_distractors:
            steps = DISTRACTOR_MOVES[self.rng.integers(5, size=self.distractors.shape[:2])]
            self.distractors = self._blocked_move(self.distractors, steps)
        terminated = np.all(self.agent == self._goal, axis=1)
        self.reached = terminated  # the goal is the only terminal state
        distance = np.abs(self.agent - self._goal).sum(axis=1) / self._max_distance
        reward = np.where(terminated, self.config.r_reached, -self.config.eta * distance)
        return reward.astype(np.float32), terminated

    def _blocked_move(self, cells: np.ndarray, moves: np.ndarray) -> np.ndarray:
        target = cells + moves
        n = self.config.size
        inside = ((target >= 0) & (target < n)).all(axis=-1)
        clipped = np.minimum(np.maximum(target, 0), n - 1)
        free = inside & ~self.config.walls[clipped[..., 0], clipped[..., 1]]
        return np.where(free[..., None], target, cells)

    def observe(self) -> np.ndarray:
        """(n_envs, 50, 50, 3) uint8 frames of the current states."""
        return self.renderer.render(self.agent, self.distractors)

    def state(self) -> np.ndarray:
        """(n_envs, 2 + 2 * n_distractors) float32: agent (row, col), then each distractor's."""
        parts = [self.agent, self.distractors.reshape(self.n_envs, -1)]
        return np.concatenate(parts, axis=1).astype(np.float32)
