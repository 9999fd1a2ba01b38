"""The documentation (the guide under docs/) quotes the code's numbers; these tests keep the two
in step."""

from __future__ import annotations

import re
from pathlib import Path

from sarl_cli.envs.maze import MAX_SIZE
from sarl_cli.envs.registry import ENV_ENTRIES, PRESETS

ROOT = Path(__file__).resolve().parents[1]


def _table_rows(text: str, first_cell: str) -> dict[str, list[str]]:
    rows = {}
    for line in text.splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and re.fullmatch(first_cell, cells[0]):
            rows[cells[0]] = cells
    return rows


def test_dataset_recipes_match_the_presets():
    rows = _table_rows((ROOT / "datasets" / "README.md").read_text(), r"(maze|robot)[\w-]*")
    assert set(rows) == set(PRESETS)
    for name, preset in PRESETS.items():
        assert rows[name][1] == preset.env_id
        assert int(rows[name][2]) == preset.recipe_samples
        # the command collects the recipe's size, whatever collect's default
        pinned = f" --samples {preset.recipe_samples}"
        expected = f"sarl collect --env {name}{pinned if preset.quick_samples else ''}"
        assert rows[name][4] == expected


GUIDE = ROOT / "docs" / "guide"


def test_the_guides_env_table_matches_the_registry():
    rows = _table_rows((GUIDE / "environments.md").read_text(), r"sarl/\w+-v\d")
    assert set(rows) == {entry.env_id for entry in ENV_ENTRIES}
    for entry in ENV_ENTRIES:
        assert int(rows[entry.env_id][2]) == entry.max_episode_steps


def test_every_guarantee_names_a_test_that_exists():
    guarantees = (GUIDE / "guarantees.md").read_text()
    named = re.findall(r"`(test_\w+\.py)?(?:::(test_\w+))?`", guarantees)
    assert len(named) >= 10
    current = None
    for module, test in named:
        current = module or current
        source = (ROOT / "tests" / current).read_text()
        if test:
            assert re.search(rf"^def {test}\(", source, re.M), f"{current}::{test} is gone"


def test_the_guide_quotes_the_maze_size_limit():
    assert f"sizes up to {MAX_SIZE}" in (GUIDE / "commands.md").read_text()
    assert f"larger than {MAX_SIZE}×{MAX_SIZE}" in (GUIDE / "guarantees.md").read_text()
