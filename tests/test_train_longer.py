"""``fit-policy --resume --steps N``: a finished run trains on to a larger N from its checkpoint
(weights, replay, generators, open episodes), to the bits of a run trained to N in one go."""

from __future__ import annotations

import json

import pytest
import torch
from cli_helpers import assert_one_line_error, invoke

from sarl_cli.checkpoint import load_checkpoint

LOGS = ("episodes.jsonl", "evals.jsonl")
COMMON = ("--env", "sarl/Maze-v0", "--env-kwarg", "size=3", "--eval-every", 200, "--seeds", 2,
          "--set", "start_steps=100", "--set", "eval_episodes=3", "--set", "checkpoint_every=200",
          "--quiet")  # fmt: skip


def fit(repr_path, out, steps, *extra):
    return invoke("fit-policy", "--algo", "td3", "--repr", repr_path, "--steps", steps, *COMMON,
                  "--out", out, *extra)  # fmt: skip


def seed_files(run, seed):
    folder = run / f"seed-{seed}"
    meta, state = load_checkpoint(folder / "checkpoint.pt", "policy")
    return {name: (folder / name).read_bytes() for name in LOGS}, meta, state


def test_a_finished_run_extends_to_the_bits_of_one_trained_in_one_go(tiny_policy_setup, tmp_path):
    rep = tiny_policy_setup["sarl"]
    once, twice = tmp_path / "once", tmp_path / "twice"
    assert fit(rep, once, 700).exit_code == 0
    assert fit(rep, twice, 400).exit_code == 0
    shorter = seed_files(twice, 0)[0]
    extended = fit(rep, twice, 700, "--resume")
    assert extended.exit_code == 0, extended.output
    for seed in (0, 1):
        logs, meta, state = seed_files(twice, seed)
        one_go_logs, one_go_meta, one_go_state = seed_files(once, seed)
        assert logs == one_go_logs
        assert state.keys() == one_go_state.keys()
        assert all(torch.equal(state[k], one_go_state[k]) for k in state)
        assert meta["progress"] == one_go_meta["progress"] and meta["config"]["steps"] == 700
        assert meta["extensions"] == [{"from_step": 400, "to_step": 700}]
        assert "extensions" not in one_go_meta
    # the extension kept what the first 400 steps logged, and went on from there
    logs = seed_files(twice, 0)[0]
    assert all(
        logs[name].startswith(shorter[name]) and logs[name] != shorter[name] for name in LOGS
    )
    evals = [json.loads(line) for line in logs["evals.jsonl"].splitlines()]
    assert [e["env_step"] for e in evals] == [200, 400, 600, 700]  # 700: the final policy


@pytest.mark.slow
def test_an_extension_from_off_the_evaluation_grid_keeps_the_evaluation_it_ended_with(
    tiny_policy_setup, tmp_path
):
    """A run that ended at 300 steps (--eval-every 200) evaluated there; trained on to 700 it
    keeps that evaluation, and everything it trained is still the one-go run's."""
    rep, once, off_grid = tiny_policy_setup["sarl"], tmp_path / "once", tmp_path / "off-grid"
    assert fit(rep, once, 700).exit_code == 0
    assert fit(rep, off_grid, 300).exit_code == 0
    assert fit(rep, off_grid, 700, "--resume").exit_code == 0
    logs, _, state = seed_files(off_grid, 0)
    one_go_logs, _, one_go_state = seed_files(once, 0)
    assert all(torch.equal(state[k], one_go_state[k]) for k in one_go_state)
    assert logs["episodes.jsonl"] == one_go_logs["episodes.jsonl"]
    evals = [json.loads(line)["env_step"] for line in logs["evals.jsonl"].splitlines()]
    assert evals == [200, 300, 400, 600, 700]


@pytest.mark.slow
def test_extending_twice_records_each_extension(tiny_policy_setup, tmp_path):
    rep, run = tiny_policy_setup["sarl"], tmp_path / "run"
    assert fit(rep, run, 200).exit_code == 0
    assert fit(rep, run, 400, "--resume").exit_code == 0
    assert fit(rep, run, 500, "--resume").exit_code == 0
    meta = seed_files(run, 1)[1]
    assert meta["extensions"] == [
        {"from_step": 200, "to_step": 400},
        {"from_step": 400, "to_step": 500},
    ]
    assert meta["progress"]["env_step"] == 500 and meta["progress"]["complete"]
    evals = (run / "seed-1" / "evals.jsonl").read_text().splitlines()
    assert [json.loads(e)["env_step"] for e in evals] == [200, 400, 500]  # 500: the last step


@pytest.mark.parametrize(
    "steps, extra, fragment",
    [
        (200, (), "trained for 400 env steps; --resume trains on to more"),
        pytest.param(
            600,
            ("--set", "tau=0.01"),
            "trained with other settings (steps, tau)",
            marks=pytest.mark.slow,  # a second refusal: the first holds the rule by default
        ),
    ],
)
def test_fewer_steps_or_other_settings_are_still_refused(
    tiny_policy_setup, tmp_path, steps, extra, fragment
):
    rep, run = tiny_policy_setup["sarl"], tmp_path / "run"
    assert fit(rep, run, 400).exit_code == 0
    before = seed_files(run, 0)[0]
    result = fit(rep, run, steps, *extra, "--resume")
    assert_one_line_error(result, fragment)
    assert seed_files(run, 0)[0] == before
