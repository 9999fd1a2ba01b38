"""Following a policy run: TensorBoard events per seed that match the logs (resumes
included), and one line per evaluation on stderr when the output is not a terminal."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from sarl_cli.cli import app
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.stage import fit_policies

pytest.importorskip("tensorboard")
from tensorboard.backend.event_processing.event_accumulator import (  # noqa: E402
    EventAccumulator,
)

ENV = ("sarl/Maze-v0", {"size": 3})


def read_jsonl(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def scalars(folder, tag):
    events = EventAccumulator(str(folder))
    events.Reload()
    return [(e.step, e.value) for e in events.Scalars(tag)]


def test_policy_events_are_the_logged_records_of_every_seed(tiny_policy_setup, tmp_path):
    config = PolicyConfig(algo="dqn", steps=400, start_steps=100, eval_every=200, eval_episodes=2)
    out = tmp_path / "run"
    fit_policies(config, [0, 1], tiny_policy_setup["mdp-h"], *ENV, out, tensorboard=True)
    for seed in (0, 1):
        folder = out / "tensorboard" / f"seed-{seed}"
        evals = read_jsonl(out / f"seed-{seed}" / "evals.jsonl")
        for field, prefix in (
            ("mean_length", "eval"),
            ("mean_return", "eval"),
            ("q_loss", "train"),
        ):
            logged = [(e["env_step"], e[field]) for e in evals if field in e]
            events = scalars(folder, f"{prefix}/{field}")
            assert [step for step, _ in events] == [step for step, _ in logged]
            assert [v for _, v in events] == pytest.approx([v for _, v in logged], rel=1e-6)
        episodes = read_jsonl(out / f"seed-{seed}" / "episodes.jsonl")
        lengths = scalars(folder, "episode/length")
        assert [(s, int(v)) for s, v in lengths] == [(e["env_step"], e["length"]) for e in episodes]
    # the run folder with its events is still one sarl accepts again
    fit_policies(config, [0, 1], tiny_policy_setup["mdp-h"], *ENV, out, resume=True)


def test_fit_policy_off_a_terminal_prints_a_line_per_evaluation(tiny_policy_setup, tmp_path):
    command = [
        sys.executable, "-m", "sarl_cli", "fit-policy", "--algo", "dqn",
        "--repr", str(tiny_policy_setup["mdp-h"]), "--seeds", "2", "--steps", "300",
        "--eval-every", "150", "--set", "start_steps=100", "--set", "eval_episodes=2",
        "--out", str(tmp_path / "run"),
    ]  # fmt: skip
    piped = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)
    assert piped.returncode == 0, piped.stderr
    lines = [line for line in piped.stderr.splitlines() if line.startswith("seed ")]
    assert sorted(line.split()[:4] for line in lines) == [
        ["seed", s, "step", n] for s in "01" for n in ("150", "300")
    ]
    assert all("elapsed" in line and "left" in line for line in lines)
    quiet = CliRunner().invoke(app, [*command[3:], "--quiet", "--force"])  # no terminal either
    assert quiet.exit_code == 0 and "seed 0" not in quiet.stderr, quiet.output
