"""The maze's dynamics, reward and rendering, checked on the batched core."""

from __future__ import annotations

import numpy as np
import pytest

from sarl_cli.envs.maze import BatchedMaze
from sarl_cli.envs.maze_config import ACTION_NAMES, MAX_SIZE, MazeConfig
from sarl_cli.envs.maze_render import AGENT, DISTRACTOR_COLORS, MazeRenderer
from sarl_cli.errors import UsageError

N, E, S, W = (ACTION_NAMES.index(a) for a in ("N", "E", "S", "W"))
NE, SE, SW, NW = (ACTION_NAMES.index(a) for a in ("NE", "SE", "SW", "NW"))


def make(n_envs: int = 1, seed: int = 0, **kwargs) -> BatchedMaze:
    return BatchedMaze(MazeConfig.from_kwargs(**kwargs), n_envs, np.random.default_rng(seed))


def place(maze: BatchedMaze, *cells) -> None:
    maze.agent[:] = np.array(cells)


def test_moves_and_grid_boundary():
    maze = make(4, size=5)
    place(maze, (2, 2), (2, 2), (0, 0), (4, 4))
    maze.step(np.array([N, E, N, S]))
    np.testing.assert_array_equal(maze.agent, [[1, 2], [2, 3], [0, 0], [4, 4]])
    maze.step(np.array([W, S, W, E]))
    np.testing.assert_array_equal(maze.agent, [[1, 1], [3, 3], [0, 0], [4, 4]])


def test_moving_into_a_wall_leaves_the_agent_in_place():
    layout = ["....", ".#..", "....", "...G"]
    maze = make(2, layout=layout)
    place(maze, (0, 1), (1, 0))
    maze.step(np.array([S, E]))  # both into the wall at (1, 1)
    np.testing.assert_array_equal(maze.agent, [[0, 1], [1, 0]])
    assert maze.config.goal == (3, 3)


def test_diagonals_of_8_action_mazes():
    maze = make(4, size=6, n_actions=8)
    place(maze, (2, 2), (2, 2), (2, 2), (0, 0))
    maze.step(np.array([NE, SE, SW, NW]))
    np.testing.assert_array_equal(maze.agent, [[1, 3], [3, 3], [3, 1], [0, 0]])
    with pytest.raises(ValueError):
        make(1, size=6, n_actions=4).step(np.array([NE]))


def test_entering_the_goal_terminates_with_r_reached():
    maze = make(2, size=4, goal=(0, 3), r_reached=2.5)
    place(maze, (0, 2), (1, 3))
    reward, terminated = maze.step(np.array([E, S]))
    assert terminated.tolist() == [True, False]
    assert reward[0] == 2.5 and reward[1] < 0


def test_reward_falls_with_distance_and_is_normalised():
    config = MazeConfig.from_kwargs(size=6, eta=1.0)
    free = config.free_cells
    maze = make(len(free), size=6)
    maze.agent[:] = free
    # stepping west from column 0 keeps every agent in place, so rewards are per cell
    maze.agent[:, 1] = 0
    reward, terminated = maze.step(np.full(len(free), W))
    distance = np.abs(maze.agent - np.array(config.goal)).sum(axis=1)
    assert not terminated.any()
    np.testing.assert_allclose(reward, -distance / config.max_distance, rtol=1e-6)
    assert reward.min() == pytest.approx(-1.0)
    order = np.argsort(distance)
    assert np.all(np.diff(reward[order]) <= 0)


@pytest.mark.parametrize("size", [6, 14])
def test_paper_eta_gives_the_same_rewards_with_the_papers_normaliser(size):
    """The paper divides the distance by the number of cells; paper_eta is its equal eta."""
    config = MazeConfig.from_kwargs(size=size, eta=0.5)
    free = config.free_cells
    maze = make(len(free), size=size, eta=0.5)
    maze.agent[:] = free
    maze.agent[:, 1] = 0  # stepping west from column 0: every agent stays put
    reward, terminated = maze.step(np.full(len(free), W))
    manhattan = np.abs(maze.agent - np.array(config.goal)).sum(axis=1)
    paper = np.where(terminated, config.r_reached, -config.paper_eta() * manhattan / len(free))
    np.testing.assert_allclose(reward, paper, rtol=1e-6)
    assert config.paper_eta() == pytest.approx(0.5 * size**2 / (2 * size - 2))


def test_starts_avoid_the_goal_and_walls():
    maze = make(2000, seed=1, layout=["..#", "#..", "..G"])
    maze.reset()
    cells = {tuple(c) for c in maze.agent}
    assert (2, 2) not in cells and (0, 2) not in cells and (1, 0) not in cells
    assert len(cells) == 6  # every other free cell is a start


def test_distractors_move_without_changing_reward_or_agent():
    plain, busy = make(16, seed=5, size=5), make(16, seed=6, size=5, n_distractors=3)
    plain.reset()
    busy.reset()
    busy.agent[:] = plain.agent
    actions = np.random.default_rng(0).integers(4, size=(20, 16))
    moved = False
    for a in actions:
        before = busy.distractors.copy()
        r_plain, t_plain = plain.step(a)
        r_busy, t_busy = busy.step(a)
        np.testing.assert_array_equal(plain.agent, busy.agent)
        np.testing.assert_array_equal(r_plain, r_busy)
        np.testing.assert_array_equal(t_plain, t_busy)
        moved |= not np.array_equal(before, busy.distractors)
        assert np.all((busy.distractors >= 0) & (busy.distractors < 5))
    assert moved


def test_distractors_are_drawn_beneath_agent_and_target():
    def mask(frame, color):
        return np.all(frame == color, axis=-1)

    yellow = (255, 255, 0)
    plain = make(1, size=5, target_color="yellow")
    place(plain, (2, 2))
    clean = plain.observe()[0]
    maze = make(1, size=5, n_distractors=1, target_color="yellow")
    place(maze, (2, 2))
    maze.distractors[:] = [[[0, 0]]]
    assert mask(maze.observe()[0], DISTRACTOR_COLORS[0]).any()
    for cell, peeks_out in (([2, 2], True), ([4, 4], False)):  # under the agent, the target
        maze.distractors[:] = [[cell]]
        frame = maze.observe()[0]
        assert mask(frame, DISTRACTOR_COLORS[0]).any() == peeks_out  # around the triangle
        np.testing.assert_array_equal(mask(frame, AGENT), mask(clean, AGENT))
        np.testing.assert_array_equal(mask(frame, yellow), mask(clean, yellow))


@pytest.mark.parametrize("size", [5, 6, 14])
def test_every_cell_is_visible(size):
    config = MazeConfig.from_kwargs(size=size, n_actions=8)
    free = config.free_cells
    maze = make(len(free), size=size, n_actions=8)
    maze.agent[:] = free
    frames = maze.observe()
    red = np.all(frames == AGENT, axis=-1)
    assert red.any(axis=(1, 2)).all(), "an agent cell rendered no pixel"
    # the agent's pixels lie inside its own cell's square of the image
    centres = (np.arange(50) + 0.5) * size / 50
    cell_of_pixel = np.floor(centres).astype(int)
    for k, (row, col) in enumerate(free):
        rows, cols = np.nonzero(red[k])
        assert np.all(cell_of_pixel[rows] == row) and np.all(cell_of_pixel[cols] == col)
    # distinct cells give distinct frames
    assert len({f.tobytes() for f in frames}) == len(free)


def _distinct_agent_frames(size: int) -> tuple[int, int]:
    """(free cells, distinct frames) when the agent visits every cell of an open room."""
    config = MazeConfig(np.zeros((size, size), dtype=bool), (size - 1, size - 1))
    cells = config.free_cells
    frames = MazeRenderer(config).render(cells, np.zeros((len(cells), 0, 2), dtype=np.int64))
    return len(cells), len({f.tobytes() for f in frames})


def test_max_size_is_the_largest_with_a_distinct_frame_per_cell():
    for size in range(2, MAX_SIZE + 1):
        cells, distinct = _distinct_agent_frames(size)
        assert distinct == cells, f"size {size}: {cells - distinct} cells drawn alike"
    cells, distinct = _distinct_agent_frames(MAX_SIZE + 1)
    assert distinct < cells
    with pytest.raises(UsageError, match=f"exceeds {MAX_SIZE}"):
        MazeConfig.from_kwargs(size=MAX_SIZE + 1)
    with pytest.raises(UsageError, match=f"exceeds {MAX_SIZE}"):
        MazeConfig.from_kwargs(layout=["." * (MAX_SIZE + 1)] * (MAX_SIZE + 1))


def test_observation_is_a_function_of_the_state():
    maze = make(64, seed=2, size=5, n_distractors=2)
    maze.reset()
    frames, states = maze.observe(), maze.state()
    again = make(64, seed=99, size=5, n_distractors=2)
    again.agent[:] = states[:, :2].astype(int)
    again.distractors[:] = states[:, 2:].reshape(64, 2, 2).astype(int)
    np.testing.assert_array_equal(frames, again.observe())


@pytest.mark.parametrize(
    "kwargs",
    [
        {"size": 1},
        {"n_actions": 5},
        {"n_distractors": 4},
        {"goal": (9, 9)},
        {"layout": ["..", "."]},
        {"layout": ["GG", ".."]},
        {"layout": ["ab", ".."]},
        {"layout": ["#G", "##"]},
        {"layout": ["..", "#."], "goal": (1, 0)},
        {"target_color": "red"},
        {"size": 2.5},
        {"size": True},
        {"n_actions": 4.0},
        {"goal": (1.7, 2.2)},
        {"goal": (True, 1)},
        {"eta": float("nan")},
        {"eta": "abc"},
        {"r_reached": float("inf")},
        {"n_distractors": 1.0},
    ],
)
def test_bad_maze_arguments_raise_usage_errors(kwargs):
    with pytest.raises(UsageError):
        MazeConfig.from_kwargs(**kwargs)


def test_shortest_paths_match_manhattan_and_chebyshev_in_open_rooms():
    four = MazeConfig.from_kwargs(size=5, goal=(1, 3))
    eight = MazeConfig.from_kwargs(size=5, goal=(1, 3), n_actions=8)
    rows, cols = np.indices((5, 5))
    np.testing.assert_array_equal(four.shortest_path_lengths(), abs(rows - 1) + abs(cols - 3))
    np.testing.assert_array_equal(
        eight.shortest_path_lengths(), np.maximum(abs(rows - 1), abs(cols - 3))
    )


def test_shortest_paths_go_around_walls():
    config = MazeConfig.from_kwargs(layout=["...", "##.", "G.."])
    steps = config.shortest_path_lengths()
    assert steps[0, 0] == 6 and steps[1, 0] == -1 and steps[2, 0] == 0
