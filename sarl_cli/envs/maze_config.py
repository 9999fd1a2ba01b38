"""A grid maze's layout and settings (:class:`MazeConfig`), and the moves of its actions.

Kept apart from the dynamics (:mod:`sarl_cli.envs.maze`) and the rendering
(:mod:`sarl_cli.envs.maze_render`), which both read it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sarl_cli.errors import UsageError
from sarl_cli.validation import finite_float, integer

#: Frames are FRAME_SIZE x FRAME_SIZE RGB.
FRAME_SIZE = 50
#: (d_row, d_col) for each action: N, E, S, W, then the diagonals NE, SE, SW, NW.
MOVES = np.array([[-1, 0], [0, 1], [1, 0], [0, -1], [-1, 1], [1, 1], [1, -1], [-1, -1]])
ACTION_NAMES = ("N", "E", "S", "W", "NE", "SE", "SW", "NW")
#: Distractor moves: stay, N, E, S, W.
DISTRACTOR_MOVES = np.array([[0, 0], [-1, 0], [0, 1], [1, 0], [0, -1]])
MAX_DISTRACTORS = 3
#: Largest N for which every cell of an N×N maze renders as a distinct frame: cells of at
#: least 2 px. Measured: sizes 26-29 draw some cells identically (tests/test_maze_dynamics.py).
MAX_SIZE = FRAME_SIZE // 2


@dataclass(frozen=True)
class MazeConfig:
    """The static description of a maze: its walls, goal, action set, distractors and reward.

    Build it with :meth:`from_kwargs`, which validates the user-facing arguments.
    """

    walls: np.ndarray  # (N, N) bool, True where a cell is a wall
    goal: tuple[int, int]
    n_actions: int = 4
    n_distractors: int = 0
    r_reached: float = 1.0
    eta: float = 1.0
    target_color: str = "green"

    @property
    def size(self) -> int:
        return int(self.walls.shape[0])

    @property
    def free_cells(self) -> np.ndarray:
        """(F, 2) array of the non-wall cells in row-major order."""
        return np.argwhere(~self.walls)

    @property
    def max_distance(self) -> int:
        """Largest Manhattan distance from a free cell to the goal (the reward's normaliser)."""
        return int(np.abs(self.free_cells - np.array(self.goal)).sum(axis=1).max())

    def paper_eta(self) -> float:
        """The eta of the paper's normaliser (Manhattan distance over the number of free
        cells) that gives exactly this maze's rewards: ``eta * free cells / max_distance``."""
        return self.eta * len(self.free_cells) / self.max_distance

    @property
    def state_dim(self) -> int:
        return 2 + 2 * self.n_distractors

    def shortest_path_lengths(self) -> np.ndarray:
        """(N, N) fewest steps from each cell to the goal under this maze's moves; -1 for walls
        and cells that cannot reach it (breadth-first search from the goal)."""
        n = self.size
        steps = np.full((n, n), -1, dtype=np.int64)
        steps[self.goal] = 0
        frontier = [self.goal]
        while frontier:
            nxt = []
            for row, col in frontier:
                for d_row, d_col in MOVES[: self.n_actions]:
                    r, c = row + d_row, col + d_col
                    if 0 <= r < n and 0 <= c < n and not self.walls[r, c] and steps[r, c] < 0:
                        steps[r, c] = steps[row, col] + 1
                        nxt.append((r, c))
            frontier = nxt
        return steps

    @classmethod
    def from_kwargs(
        cls,
        size: int | None = None,
        n_actions: int = 4,
        goal: Sequence[int] | None = None,
        layout: str | Sequence[str] | None = None,
        n_distractors: int = 0,
        r_reached: float = 1.0,
        eta: float = 1.0,
        target_color: str = "green",
    ) -> MazeConfig:
        """Validate the gymnasium kwargs of ``sarl/Maze-v0`` and build the config.

        Args:
            size: N for an open N×N room; implied by ``layout`` when that is given.
            n_actions: 4 (N, E, S, W) or 8 (adds the diagonals).
            goal: the goal cell (row, col); defaults to the layout's ``G``, else the
                bottom-right cell.
            layout: rows of ``#`` (wall), ``.`` (free) and ``G`` (goal), as a list of strings
                or one string with newlines.
            n_distractors: 0 to 3 randomly moving circles that do not affect dynamics.
            r_reached: reward for entering the goal.
            eta: scale of the distance penalty.
            target_color: ``green`` or ``yellow`` (the paper's distractor maze uses yellow).
        """
        walls, layout_goal = _parse_layout(layout) if layout is not None else (None, None)
        if walls is None:
            size = integer("maze size", 6 if size is None else size, minimum=2)
            walls = np.zeros((size, size), dtype=bool)
        elif size is not None and size != walls.shape[0]:
            raise UsageError(
                f"size={size} contradicts the {walls.shape[0]}x{walls.shape[0]} layout"
            )
        n = walls.shape[0]
        if n > MAX_SIZE:
            raise UsageError(
                f"maze size {n} exceeds {MAX_SIZE}: a {FRAME_SIZE}x{FRAME_SIZE} frame cannot "
                "draw more cells as distinct images"
            )
        if goal is None:
            goal = layout_goal if layout_goal is not None else (n - 1, n - 1)
        elif layout_goal is not None and tuple(goal) != layout_goal:
            raise UsageError(f"goal={list(goal)} contradicts the layout's G at {list(layout_goal)}")
        goal = _validate_cell(goal, walls)
        if type(n_actions) is not int or n_actions not in (4, 8):
            raise UsageError(f"n_actions must be 4 or 8, got {n_actions!r}")
        if integer("n_distractors", n_distractors, minimum=0) > MAX_DISTRACTORS:
            raise UsageError(f"n_distractors must be 0..{MAX_DISTRACTORS}, got {n_distractors!r}")
        if target_color not in ("green", "yellow"):
            raise UsageError(f"target_color must be 'green' or 'yellow', got {target_color!r}")
        if (~walls).sum() < 2:
            raise UsageError("a maze needs at least two free cells (a start and the goal)")
        r_reached, eta = finite_float("r_reached", r_reached), finite_float("eta", eta)
        return cls(walls, goal, n_actions, n_distractors, r_reached, eta, target_color)


def _parse_layout(layout: str | Sequence[str]) -> tuple[np.ndarray, tuple[int, int] | None]:
    rows = layout.strip().splitlines() if isinstance(layout, str) else list(layout)
    rows = [row.strip() for row in rows if row.strip()]
    if not rows or any(len(row) != len(rows) for row in rows):
        raise UsageError("a maze layout must be a square of '#', '.' and 'G' characters")
    if set("".join(rows)) - set("#.G"):
        raise UsageError("a maze layout may only contain '#' (wall), '.' (free) and 'G' (goal)")
    grid = np.array([list(row) for row in rows])
    goals = [tuple(int(v) for v in cell) for cell in np.argwhere(grid == "G")]
    if len(goals) > 1:
        raise UsageError("a maze layout may contain at most one 'G'")
    return grid == "#", (goals[0] if goals else None)


def _validate_cell(cell: Sequence[int], walls: np.ndarray) -> tuple[int, int]:
    try:
        row, col = cell
        row, col = integer("goal row", row), integer("goal col", col)
    except (TypeError, ValueError, UsageError):
        raise UsageError(f"goal must be a (row, col) pair of integers, got {cell!r}") from None
    n = walls.shape[0]
    if not (0 <= row < n and 0 <= col < n) or walls[row, col]:
        raise UsageError(f"goal {[row, col]} is outside the maze or on a wall")
    return row, col
