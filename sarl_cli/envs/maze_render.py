"""Analytic rendering of grid mazes to 50×50 RGB frames.

Shapes are defined in continuous cell coordinates and sampled at pixel centres, so every cell's
content stays visible when cells are not a whole number of pixels wide (3.6 px at N=14).
Without distractors a frame depends only on the agent's cell, so all frames are rendered once
into a table and observing is a gather; distractors are painted on top of that, beneath the
agent, target and walls.
"""

from __future__ import annotations

import numpy as np

from sarl_cli.envs.maze_config import FRAME_SIZE, MazeConfig

FLOOR = (0, 0, 0)
WALL = (128, 128, 128)
AGENT = (255, 0, 0)
TARGET_COLORS = {"green": (0, 255, 0), "yellow": (255, 255, 0)}
DISTRACTOR_COLORS = ((0, 96, 255), (255, 0, 255), (0, 255, 255))


def _cell_coordinates(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel: its cell index and its position inside that cell in [0, 1), along one axis."""
    grid = (np.arange(FRAME_SIZE) + 0.5) * size / FRAME_SIZE
    cell = np.floor(grid).astype(np.int64)
    return cell, grid - cell


def _shape_masks(size: int, inside) -> np.ndarray:
    """(size*size, H, W) bool: for each cell, the pixels where ``inside(y, x)`` holds."""
    cell, local = _cell_coordinates(size)
    y, x = np.meshgrid(local, local, indexing="ij")
    in_shape = inside(y, x)
    row, col = np.meshgrid(cell, cell, indexing="ij")
    flat_cell = row * size + col
    masks = np.zeros((size * size, FRAME_SIZE, FRAME_SIZE), dtype=bool)
    masks[flat_cell, np.arange(FRAME_SIZE)[:, None], np.arange(FRAME_SIZE)[None, :]] = in_shape
    return masks


def _triangle(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    top, bottom, half_base = 0.05, 0.95, 0.48
    half_width = half_base * (y - top) / (bottom - top)
    return (y >= top) & (y <= bottom) & (np.abs(x - 0.5) <= half_width)


def _square(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return (np.abs(y - 0.5) <= 0.36) & (np.abs(x - 0.5) <= 0.36)


def _circle(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return (y - 0.5) ** 2 + (x - 0.5) ** 2 <= 0.42**2


class MazeRenderer:
    """Renders a :class:`MazeConfig` for batches of agent and distractor cells."""

    obs_shape = (FRAME_SIZE, FRAME_SIZE, 3)

    def __init__(self, config: MazeConfig) -> None:
        n = config.size
        self.size = n
        agent_masks = _shape_masks(n, _triangle)
        self._circle_masks = _shape_masks(n, _circle)
        wall_pixels = _shape_masks(n, lambda y, x: np.ones_like(y, dtype=bool))[
            np.flatnonzero(config.walls.ravel())
        ].any(axis=0)
        goal_pixels = _shape_masks(n, _square)[config.goal[0] * n + config.goal[1]]
        background = np.zeros(self.obs_shape, dtype=np.uint8)
        background[:] = FLOOR
        background[wall_pixels] = WALL
        background[goal_pixels] = TARGET_COLORS[config.target_color]
        self._frames = np.repeat(background[None], n * n, axis=0)
        self._frames[agent_masks] = AGENT
        # Pixels a distractor may not paint: walls, the target and the agent drawn above it.
        self._covered = agent_masks | (wall_pixels | goal_pixels)[None]

    def render(self, agent: np.ndarray, distractors: np.ndarray) -> np.ndarray:
        """Frames for agents at ``agent`` (B, 2) and distractors at ``distractors`` (B, D, 2)."""
        agent_flat = agent[:, 0] * self.size + agent[:, 1]
        frames = self._frames[agent_flat]
        if distractors.shape[1]:
            covered = self._covered[agent_flat]
            # Later distractors are painted over earlier ones.
            for k in range(distractors.shape[1]):
                cells = distractors[:, k, 0] * self.size + distractors[:, k, 1]
                paint = self._circle_masks[cells] & ~covered
                frames[paint] = DISTRACTOR_COLORS[k]
        return frames
