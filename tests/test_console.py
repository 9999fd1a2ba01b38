"""The progress display: one whole-run bar that fits 80 columns, permanent lines above it."""

from __future__ import annotations

import io
import re
import subprocess
import sys

import torch
from conftest import ProgressRecorder
from typer.testing import CliRunner

from sarl_cli.cli import app
from sarl_cli.console import RunClock, StageProgress, terminal_progress
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.stage import fit_representation

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def render(width: int, steps: int = 300) -> list[str]:
    """What a stage's progress leaves on a ``width``-column terminal."""
    screen = io.StringIO()
    from rich.console import Console

    target = Console(file=screen, width=width, force_terminal=True, color_system=None)
    with terminal_progress(target) as progress:
        progress.start("fit-repr jsae-c on a long description", steps)
        for k in range(steps):
            progress.advance(1)
            if k % 100 == 99:
                progress.log(f"epoch {k // 100 + 1}/3  reconstruction 0.6001  total 1.9843")
    text = ANSI.sub("", screen.getvalue()).replace("\r", "\n")
    return [line for line in text.split("\n") if line.strip()]


def test_the_bar_shows_count_rate_and_time_left_within_80_columns():
    lines = render(80)
    assert max(len(line) for line in lines) <= 80
    final = lines[-1]
    assert "300/300" in final and "/s" in final and "0:00:00" in final
    assert final.startswith("fit-repr jsae-c on a lon")  # the description is cut, not the bar
    epochs = [line for line in lines if line.startswith("epoch ")]
    assert [line.split()[1] for line in epochs] == ["1/3", "2/3", "3/3"]


def test_nothing_is_drawn_off_a_terminal():
    screen = io.StringIO()
    from rich.console import Console

    with terminal_progress(Console(file=screen, width=80)) as progress:
        progress.start("collect", 10)
        progress.advance(10)
        progress.log("epoch 1/1")
    assert screen.getvalue() == ""


def test_stages_report_the_whole_run_and_one_line_per_epoch(tiny_maze_store, tmp_path):
    recorder = ProgressRecorder()
    config = ReprConfig(method="mdp-h", epochs=3, batch_size=128)
    fit_representation(
        tiny_maze_store, config, torch.device("cpu"), tmp_path / "r.pt", False, recorder
    )
    ((description, total),) = recorder.calls["start"]
    assert description == "fit-repr mdp-h, paper φ_e" and sum(recorder.calls["advance"]) == total
    assert total % 3 == 0 and total > 0
    assert [line.split()[1] for line in recorder.calls["log"]] == ["1/3", "2/3", "3/3"]
    assert all("transition" in line and "held-out total" in line for line in recorder.calls["log"])
    counted = ProgressRecorder()
    collect(
        resolve_env("sarl/Maze-v0", {"size": 3}),
        CollectConfig(n_samples=500, n_envs=7),
        tmp_path / "d.zarr",
        progress=counted,
    )
    assert counted.calls["start"] == [("collect sarl/Maze-v0", 500)]
    assert sum(counted.calls["advance"]) == 500


def test_logged_lines_end_with_elapsed_time_and_time_left():
    now = [100.0]
    lines = []
    progress = RunClock(lambda: now[0]).wrap(StageProgress(log=lines.append))
    progress.start("fit-repr sarl", 100)
    progress.log("epoch 0/4")
    progress.advance(25)
    now[0] = 110.0
    progress.log("epoch 1/4")
    assert lines == [
        "epoch 0/4  [elapsed 0:00:00, left ?]",
        "epoch 1/4  [elapsed 0:00:10, left 0:00:30]",
    ]


def test_off_a_terminal_fit_repr_prints_one_line_per_epoch_and_quiet_none(
    tiny_maze_store, tmp_path
):
    """Output to a pipe (as under nohup or ``| tee log``): one whole line per epoch on stderr,
    the summary on stdout; --quiet leaves only the summary."""
    command = [sys.executable, "-m", "sarl_cli", "fit-repr", "--method", "mdp-h"]
    command += ["--data", str(tiny_maze_store), "--epochs", "2", "--patience", "0"]
    command += ["--batch-size", "128", "--out", str(tmp_path / "r.pt"), "--force"]
    run = subprocess.run(command, capture_output=True, text=True, timeout=300, check=True)
    lines = run.stderr.splitlines()
    assert [line.split()[1] for line in lines] == ["1/2", "2/2"], run.stderr
    pattern = r"epoch \d/2  transition \S+ .* held-out total \S+  \[elapsed [\d:]+, left [\d:]+\]"
    assert all(re.fullmatch(pattern, line) for line in lines), lines
    assert "epoch" not in run.stdout and "wrote" in run.stdout
    quiet = CliRunner().invoke(app, [*command[3:], "--quiet"])  # no terminal either way
    assert quiet.exit_code == 0 and quiet.stderr == "" and "wrote" in quiet.stdout
