"""The gymnasium view of one grid maze: a thin wrapper over a one-maze :class:`BatchedMaze`."""

from __future__ import annotations

from typing import Any

import numpy as np

from sarl_cli.envs.batched_view import BatchedEnvView
from sarl_cli.envs.maze import BatchedMaze, MazeConfig


class MazeEnv(BatchedEnvView):
    """Steer a red triangle to the target square of an N×N grid, seen as a 50×50 RGB image.

    ## Description
    The paper's grid-world (Botteghi et al. 2021, §5.1). The agent moves one cell per step; the
    target cell is fixed; optional distractor circles wander at random without any effect.

    ## Action Space
    ``Discrete(4)``: 0 N, 1 E, 2 S, 3 W; ``Discrete(8)`` adds 4 NE, 5 SE, 6 SW, 7 NW. A move off
    the grid or into a wall leaves the agent in place.

    ## Observation Space
    ``Box(0, 255, (50, 50, 3), uint8)``, laid out (H, W, C): the whole maze, rendered
    deterministically from the agent's (and distractors') cells.

    ## Rewards
    After the move: ``r_reached`` on entering the goal, else ``-eta * d`` with ``d`` the
    Manhattan distance to the goal over the largest such distance in the maze (the paper
    divides by the number of cells instead; ``MazeConfig.paper_eta`` gives its equal eta).

    ## Starting State
    The agent starts on a uniformly random free cell other than the goal; distractors on
    uniformly random free cells.

    ## Episode End
    Terminates on reaching the goal; truncation comes from the registered time limit.

    ## Info
    ``info["state"]`` float32 (agent row, agent col, then distractor rows/cols);
    ``info["goal"]`` the goal's (row, col); ``info["is_success"]`` True on reaching it.

    ## Arguments
    ``size``, ``n_actions`` (4 or 8), ``goal`` (row, col), ``layout`` (rows of ``#``/``.``/``G``),
    ``n_distractors`` (0-3), ``r_reached`` (1.0), ``eta`` (1.0), ``target_color``
    (``green``/``yellow``); see :meth:`MazeConfig.from_kwargs`.

    ## Version History
    - v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self.config = MazeConfig.from_kwargs(**kwargs)
        self._maze = BatchedMaze(self.config, 1, np.random.default_rng())
        super().__init__(self._maze, self.config.goal, render_mode)
        self._shortest: np.ndarray | None = None

    def render(self) -> np.ndarray:
        return self._maze.observe()[0]

    def shortest_path_length(self) -> int:
        """Fewest steps from the agent's current cell to the goal (for optimality gaps)."""
        if self._shortest is None:
            self._shortest = self.config.shortest_path_lengths()
        row, col = self._maze.agent[0]
        return int(self._shortest[row, col])
