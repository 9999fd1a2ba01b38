"""Latent planning: optimal on an exact latent model, good on a learned one, refused without R̄."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn
from typer.testing import CliRunner

import sarl_cli
from sarl_cli.actions import ActionSpace
from sarl_cli.cli import app
from sarl_cli.commands.common import parse_key_values
from sarl_cli.data import load_dataset
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.envs.maze_config import FRAME_SIZE, MOVES, MazeConfig
from sarl_cli.envs.maze_render import AGENT
from sarl_cli.errors import UsageError
from sarl_cli.methods import ReprConfig
from sarl_cli.policy import stage
from sarl_cli.policy.agents.plan import LatentPlanner
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.repr.api import Representation
from sarl_cli.repr.stage import fit_representation

SIZE = 4
#: The dataset fields a plan is solved from.
PLAN_FIELDS = ("obs", "next_obs", "action", "reward", "terminated")
SOUTH = 2


class ExactMaze(nn.Module):
    """A hand-built perfect representation of an open SIZE×SIZE maze: s̄ is the agent's cell
    (read off the frame), T̄ moves it exactly, R̄ is the env's reward."""

    name = "exact"
    has_action_encoder = False
    reads_state = False
    obs_shape = (FRAME_SIZE, FRAME_SIZE, 3)

    def __init__(self, maze: MazeConfig) -> None:
        super().__init__()
        self.maze, self.n_actions = maze, maze.n_actions
        self.config = SimpleNamespace(latent_dim=2)
        self.anchor = nn.Parameter(torch.zeros(1))  # where Representation looks for the device
        self.transition, self.reward = self._next, self._reward

    def encode_many(self, frames: torch.Tensor) -> torch.Tensor:
        red = (frames == torch.tensor(AGENT, dtype=frames.dtype)).all(-1).float()
        grid = (torch.arange(FRAME_SIZE) + 0.5) * SIZE / FRAME_SIZE
        rows = (red.sum(2) * grid).sum(1) / red.sum((1, 2))
        cols = (red.sum(1) * grid).sum(1) / red.sum((1, 2))
        return torch.stack([rows, cols], dim=1).floor()

    def latent_action(self, latent: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return F.one_hot(actions, self.n_actions).float()

    def _next(self, latent: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        moves = torch.as_tensor(MOVES[: self.n_actions], dtype=torch.float32)
        return (latent + x @ moves).clamp(0, SIZE - 1)

    def predict_next(self, latent: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return self._next(latent, x)

    def _reward(self, latent: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        nxt = self._next(latent, x)
        distance = (nxt - torch.tensor(self.maze.goal, dtype=torch.float32)).abs().sum(-1)
        reached = distance == 0
        return torch.where(reached, 1.0, -distance / self.maze.max_distance)


def plan_on(
    maze: MazeConfig, env_kwargs: dict, tmp_path, plan_model: str, drop=None, **settings
) -> LatentPlanner:
    """A planner on :class:`ExactMaze`'s open-room model, solved from random data of the env
    (less the transitions ``drop`` marks, given the data's states and actions)."""
    store = tmp_path / "d.zarr"
    if not store.exists():
        collect(resolve_env("sarl/Maze-v0", env_kwargs), CollectConfig(2000, n_envs=8), store)
    rep = Representation(ExactMaze(maze), {"env_id": "sarl/Maze-v0"})
    config = PolicyConfig(algo="plan", plan_model=plan_model, **settings)
    planner = LatentPlanner.build(config, rep, ActionSpace.discrete(4), "cpu", [0])
    data = load_dataset(store)
    if drop is not None:
        keep = ~drop(np.asarray(data["state"]).astype(int), np.asarray(data["action"]))
        data = {key: np.asarray(data[key])[keep] for key in PLAN_FIELDS}
    planner.stats = planner.solve(data)
    return planner


def shortest_path_optimal(planner: LatentPlanner, maze: MazeConfig) -> bool:
    """Whether the plan's greedy move from every free cell shortens the true path to the goal by
    one (a move into a wall or off the grid stays put, as in the env)."""
    steps = maze.shortest_path_lengths()
    cells = np.argwhere(steps > 0)
    actions = planner.greedy(torch.as_tensor(cells, dtype=torch.float32)[None])[0].numpy()
    for cell, action in zip(cells, actions, strict=True):
        row, col = cell + MOVES[action]
        inside = 0 <= row < maze.size and 0 <= col < maze.size and not maze.walls[row, col]
        after = (row, col) if inside else tuple(cell)
        if steps[after] != steps[tuple(cell)] - 1:
            return False
    return True


@pytest.mark.parametrize("plan_model", ["observed", "learned"])
def test_a_plan_on_an_exact_latent_model_is_shortest_path_optimal(tmp_path, plan_model):
    maze = MazeConfig.from_kwargs(size=SIZE)
    planner = plan_on(maze, {"size": SIZE}, tmp_path, plan_model)
    assert planner.stats["plan_prototypes"] == SIZE * SIZE
    # every (cell, action) but the goal's was taken by 2000 random steps
    expected_share = pytest.approx(1 - 1 / SIZE**2) if plan_model == "observed" else 0
    assert planner.stats["plan_observed_share"] == expected_share
    assert int(planner.terminal.sum()) == 1  # the goal, entered by terminated transitions
    assert shortest_path_optimal(planner, maze)


def test_a_goal_frame_clustered_with_others_ends_the_episode_it_ended(tmp_path, monkeypatch):
    """Where k-means puts the goal's frame among frames that ended no episode (on the robot,
    whose frames never repeat), its prototype is not terminal. The transitions that entered the
    goal still end there: no value exceeds the one reward of 1 an episode can collect (counted
    as entries into the goal's prototype, the reward was collected again and again, up to
    1/(1 − γ) = 100)."""
    maze = MazeConfig.from_kwargs(size=SIZE)

    def goal_with_its_west_neighbour(self, latents):
        """Every cell its own prototype, but the goal's, which joins the cell west of it."""
        cells = [tuple(cell) for cell in latents.astype(int).tolist()]
        goal, west = maze.goal, (maze.goal[0], maze.goal[1] - 1)
        kept = sorted(set(cells) - {goal})
        members = np.array([kept.index(west if cell == goal else cell) for cell in cells])
        centres = np.stack([latents[members == i].mean(axis=0) for i in range(len(kept))])
        return centres.astype(np.float32), members

    monkeypatch.setattr(LatentPlanner, "_cluster", goal_with_its_west_neighbour)
    planner = plan_on(maze, {"size": SIZE}, tmp_path, "observed", n_prototypes=SIZE * SIZE - 1)
    assert not planner.terminal.any()  # half the goal's prototype's frames ended no episode
    values = planner.q_table.masked_fill(~planner.options, -torch.inf).amax(dim=1)
    assert float(values.max()) <= 1.0
    goal = torch.tensor([maze.goal], dtype=torch.float32)
    goals_prototype = int(torch.cdist(goal, planner.prototypes).argmin())
    assert float(values[goals_prototype]) == pytest.approx(1.0)  # one move east, and it ends


def test_observed_transitions_overrule_a_model_that_ignores_walls(tmp_path):
    """The open-room model moves through this maze's wall; the dataset saw those moves stay
    put, so only the observed plan goes round the wall (the maze14 failure of a learned T̄)."""
    layout = ["....", "###.", "....", "G..."]
    maze = MazeConfig.from_kwargs(layout=layout)
    learned = plan_on(maze, {"layout": layout}, tmp_path, "learned")
    observed = plan_on(maze, {"layout": layout}, tmp_path, "observed")
    assert not shortest_path_optimal(learned, maze)
    assert shortest_path_optimal(observed, maze)


def test_excluding_untried_pairs_keeps_the_plan_off_a_wall_no_data_ran_into(tmp_path):
    """The dataset never tries S into the wall from the top row (maze14's recorded failure: a
    pair only T̄ values, and the open-room model moves through the wall there). Valued by the
    model, the plan walks into the wall forever; with those pairs excluded it goes round."""
    layout = ["....", "###.", "....", "G..."]
    maze = MazeConfig.from_kwargs(layout=layout)

    def south_from_the_top_row(state, action):
        return (state[:, 0] == 0) & (state[:, 1] < 3) & (action == SOUTH)

    plans = {
        untried: plan_on(
            maze,
            {"layout": layout},
            tmp_path,
            "observed",
            south_from_the_top_row,
            plan_untried=untried,
        )
        for untried in ("model", "excluded")
    }
    assert not shortest_path_optimal(plans["model"], maze)
    assert shortest_path_optimal(plans["excluded"], maze)
    # 13 free cells × 4 actions; the goal is never left, so it keeps every action
    assert plans["excluded"].stats["plan_excluded_share"] == pytest.approx(3 / 52, abs=1e-4)
    assert "plan_excluded_share" not in plans["model"].stats
    top_row = torch.tensor([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]])
    assert torch.isinf(plans["excluded"].q_values(top_row)[:, SOUTH]).all()
    restored = LatentPlanner(plans["excluded"].config, plans["excluded"].rep, 4, "cpu")
    restored.load_member_state_dicts([plans["excluded"].member_state_dict(0)])
    assert torch.equal(restored.q_values(top_row), plans["excluded"].q_values(top_row))


def test_a_plan_on_a_learned_sarl_representation_reaches_the_goal(
    tiny_policy_setup, tmp_path, recorder
):
    config = PolicyConfig(algo="plan", eval_episodes=20)
    run = stage.fit_policies(
        config, [0], tiny_policy_setup["sarl"], out=tmp_path / "plan", progress=recorder
    )
    assert recorder.calls["start"] == [("plan on Maze-v0", 0)]  # it takes no env step
    assert recorder.calls["log"][0].startswith("seed 0  step 0  ")
    (meta,) = run.metas
    assert meta["progress"] == {
        "env_step": 0,
        "episodes": 0,
        "episode_lines": 0,
        "eval_lines": 1,
        "complete": True,
    }
    (record,) = [json.loads(line) for line in (tmp_path / "plan/seed-0/evals.jsonl").open()]
    assert record["env_step"] == 0 and record["success_rate"] >= 0.95
    assert record["mean_excess_steps"] <= 0.5
    policy = sarl_cli.load_policy(tmp_path / "plan/seed-0/checkpoint.pt")
    frame = load_dataset(policy.representation.metadata["inputs"]["dataset"]["path"])["obs"][0]
    assert policy.act(frame) in range(4)
    result = CliRunner().invoke(
        app, ["plot", "curves", str(tmp_path / "plan"), "--out", str(tmp_path / "f")]
    )
    assert result.exit_code == 0, result.output  # drawn as a flat reference line


def test_seeds_share_one_plan_solved_once_per_run(tiny_policy_setup, tmp_path, monkeypatch):
    """The abstract MDP depends on the representation and dataset alone: three seeds (even
    with --workers 2) solve it once and save the same plan; they differ in their starts."""
    solves = []
    solve = LatentPlanner.solve
    monkeypatch.setattr(
        LatentPlanner, "solve", lambda self, data: solves.append(1) or solve(self, data)
    )
    config = PolicyConfig(algo="plan", eval_episodes=5)
    out = tmp_path / "plan"
    run = stage.fit_policies(config, [0, 1, 2], tiny_policy_setup["sarl"], out=out, workers=2)
    assert len(solves) == 1 and sorted(m["seed"] for m in run.metas) == [0, 1, 2]
    tables = [sarl_cli.load_policy(out / f"seed-{s}/checkpoint.pt").agent.q_table for s in range(3)]
    assert all(torch.equal(tables[0], table) for table in tables[1:])


def test_a_representation_without_a_reward_model_is_refused(tiny_maze_store, tmp_path):
    config = ReprConfig(method="jsae", epochs=1, batch_size=128)
    jsae = fit_representation(
        tiny_maze_store, config, torch.device("cpu"), tmp_path / "j.pt", False
    )
    result = CliRunner().invoke(
        app,
        ["fit-policy", "--algo", "plan", "--repr", str(jsae.path), "--out", str(tmp_path / "p")],
    )
    assert result.exit_code != 0 and "Traceback" not in result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and "no R̄" in lines[0], result.output


@pytest.mark.parametrize(
    "value",
    [
        "n_prototypes=0",
        "plan_temperature=0",
        "plan_tolerance=-1",
        "plan_model=exact",
        "plan_untried=none",
    ],
)
def test_plan_settings_are_validated(value):
    with pytest.raises(UsageError):
        PolicyConfig().replace(**parse_key_values([value], "--set")).validate()


def test_plan_from_another_dataset_of_the_same_env(tiny_policy_setup, tmp_path):
    """--data plans from another dataset of the env, and the checkpoint records which."""
    other = tmp_path / "other.zarr"
    collect(resolve_env("sarl/Maze-v0", {"size": 3}), CollectConfig(n_samples=300, seed=7), other)
    config = PolicyConfig(algo="plan", eval_episodes=10)
    run = stage.fit_policies(
        config, [0], tiny_policy_setup["sarl"], out=tmp_path / "plan", data=other
    )
    (meta,) = run.metas
    recorded = meta["inputs"]["plan_dataset"]
    assert recorded["path"] == str(other.resolve())
    assert recorded["fingerprint"] == load_dataset(other).meta["fingerprint"]
    assert meta["last_eval"]["success_rate"] >= 0.9


def test_plan_data_is_checked(tiny_policy_setup, maze6_store, tmp_path):
    args = ["fit-policy", "--repr", str(tiny_policy_setup["sarl"]), "--out", str(tmp_path / "p")]
    wrong_env = CliRunner().invoke(app, [*args, "--algo", "plan", "--data", str(maze6_store[0])])
    assert wrong_env.exit_code != 0 and "not the policy's env sarl/Maze-v0" in wrong_env.output
    not_a_planner = CliRunner().invoke(app, [*args, "--algo", "dqn", "--data", str(maze6_store[0])])
    assert not_a_planner.exit_code != 0 and "learns from the env" in not_a_planner.output
