"""The progress display: one whole-run bar that fits 80 columns, permanent lines above it."""

from __future__ import annotations

import io
import re

import torch
from conftest import ProgressRecorder

from sarl_cli.console import terminal_progress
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
    assert description == "fit-repr mdp-h" and sum(recorder.calls["advance"]) == total
    assert total % 3 == 0 and total > 0
    assert [line.split()[1] for line in recorder.calls["log"]] == ["1/3", "2/3", "3/3"]
    assert all("transition" in line and " s]" in line for line in recorder.calls["log"])
    counted = ProgressRecorder()
    collect(
        resolve_env("sarl/Maze-v0", {"size": 3}),
        CollectConfig(n_samples=500, n_envs=7),
        tmp_path / "d.zarr",
        progress=counted,
    )
    assert counted.calls["start"] == [("collect sarl/Maze-v0", 500)]
    assert sum(counted.calls["advance"]) == 500
