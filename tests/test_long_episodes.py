"""Long episodes (DMC's 1,000 env steps): evaluations sized to them unless the user sets them,
and an evaluation that shows what it has played while it runs, on a terminal and off one."""

from __future__ import annotations

import dataclasses
import io
import json

from rich.console import Console
from typer.testing import CliRunner

from sarl_cli.checkpoint import file_sha256
from sarl_cli.cli import app
from sarl_cli.console import STATUS_EVERY_SECONDS, plain_lines
from sarl_cli.policy.config import LONG_EPISODE_EVALUATION, PolicyConfig, evaluation_for
from sarl_cli.policy.engine import evaluation
from sarl_cli.policy.engine.backends import run_group
from sarl_cli.policy.engine.job import SeedJob


def test_long_episodes_get_the_fields_evaluation_protocol():
    every, episodes = (
        LONG_EPISODE_EVALUATION["eval_every"],
        LONG_EPISODE_EVALUATION["eval_episodes"],
    )
    assert evaluation_for(1000, 100_000) == {"eval_every": every, "eval_episodes": episodes}
    assert evaluation_for(1000, 4000) == {"eval_every": 4000, "eval_episodes": episodes}
    assert evaluation_for(200, 100_000) == {} and evaluation_for(None, 100_000) == {}


def test_fit_policy_sizes_the_evaluation_to_long_episodes_unless_given(
    tiny_policy_setup, tmp_path, monkeypatch
):
    """The tiny maze made to last 1,000 env steps: 5 episodes, once at the end of a 200-step
    run, recorded in the checkpoint and said in a line; `--eval-every` keeps the defaults."""
    import sarl_cli.envs as envs

    real = envs.resolve_env

    def long(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), max_episode_steps=1000)

    monkeypatch.setattr(envs, "resolve_env", long)
    base = ["fit-policy", "--algo", "dqn", "--repr", str(tiny_policy_setup["mdp-h"])]
    base += ["--steps", "200", "--set", "start_steps=50", "--device", "cpu"]

    def recorded(folder):
        config = json.loads((folder / "seed-0" / "checkpoint.pt.json").read_text())["config"]
        return config["eval_every"], config["eval_episodes"]

    sized = CliRunner().invoke(app, [*base, "--out", str(tmp_path / "sized")])
    assert sized.exit_code == 0, sized.output
    assert recorded(tmp_path / "sized") == (200, 5)
    assert "evaluating 5 episodes every 200 env steps" in sized.output
    given = CliRunner().invoke(app, [*base, "--eval-every", "100", "--out", str(tmp_path / "g")])
    assert given.exit_code == 0 and recorded(tmp_path / "g") == (100, PolicyConfig().eval_episodes)
    episodes = CliRunner().invoke(
        app, [*base, "--set", "eval_episodes=2", "--out", str(tmp_path / "e")]
    )
    assert episodes.exit_code == 0 and recorded(tmp_path / "e") == (PolicyConfig().eval_every, 2)


def test_an_evaluation_says_what_it_has_played_while_it_runs(
    tiny_policy_setup, tmp_path, monkeypatch
):
    monkeypatch.setattr(evaluation, "STATUS_EVERY", 5)
    repr_path = tiny_policy_setup["mdp-h"]
    config = PolicyConfig(algo="dqn", steps=200, start_steps=50, eval_every=100, eval_episodes=3)
    job = SeedJob(
        config, "sarl/Maze-v0", {"size": 3}, str(repr_path), file_sha256(repr_path),
        str(tmp_path), False,
    )  # fmt: skip
    texts = []
    run_group([job], on_status=texts.append)
    assert texts.count(None) == 2 and texts[-1] is None  # one per evaluation, once it is done
    shown = [text for text in texts if text]
    assert shown and all(t.startswith("evaluating 3 episodes at env step ") for t in shown)
    assert any(" done, " in t and " env steps" in t for t in shown)


def test_off_a_terminal_a_status_prints_at_most_every_so_often():
    out = io.StringIO()
    target = Console(file=out, markup=False, emoji=False, width=200)
    clock = [0.0]
    shown = plain_lines(target, now=lambda: clock[0])
    shown.status("too soon")
    clock[0] = STATUS_EVERY_SECONDS + 1
    shown.status("first")
    shown.status("again too soon")
    shown.status(None)
    clock[0] = 2 * STATUS_EVERY_SECONDS + 2
    shown.status("second")
    assert out.getvalue().split() == ["first", "second"]
