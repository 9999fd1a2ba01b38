"""The import contracts of pyproject.toml (import-linter): sarl's layers, the policy stage's
own layers, and no import cycle in any package. A new upward import or cycle fails here with
the modules that tie it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")

pytestmark = pytest.mark.skipif(
    not LINT_IMPORTS.exists(), reason="import-linter is in the dev extra"
)


def lint_imports(tree: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` of the sarl_cli package under ``tree``, with the repository's
    contracts."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    return subprocess.run(
        [str(LINT_IMPORTS), "--config", str(ROOT / "pyproject.toml"), "--no-cache"],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )


def test_the_package_keeps_every_import_contract():
    done = lint_imports(ROOT)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "0 broken" in done.stdout


def copy_of_the_package(tmp_path: Path) -> Path:
    shutil.copytree(
        ROOT / "sarl_cli", tmp_path / "sarl_cli", ignore=shutil.ignore_patterns("__pycache__")
    )
    return tmp_path


def test_an_added_cycle_fails_with_the_modules_that_tie_it(tmp_path):
    tree = copy_of_the_package(tmp_path)
    config = tree / "sarl_cli" / "envs" / "maze_config.py"
    config.write_text(config.read_text() + "\nfrom sarl_cli.envs.maze import BatchedMaze\n")
    done = lint_imports(tree)
    assert done.returncode != 0
    assert "No cycles are allowed in sarl_cli.envs" in done.stdout
    assert ".maze_config -> .maze" in done.stdout or ".maze -> .maze_config" in done.stdout


def test_an_import_up_the_layers_fails_even_inside_a_function(tmp_path):
    tree = copy_of_the_package(tmp_path)
    errors = tree / "sarl_cli" / "methods" / "nets.py"
    errors.write_text(
        errors.read_text() + "\n\ndef _late():\n    from sarl_cli.policy import stage\n"
    )
    done = lint_imports(tree)
    assert done.returncode != 0
    assert "sarl_cli.methods is not allowed to import sarl_cli.policy" in done.stdout


def code_names(path: Path) -> set[str]:
    """The identifiers a module's code uses (not its comments or docstrings)."""
    with path.open("rb") as fh:
        return {t.string.lower() for t in tokenize.tokenize(fh.readline) if t.type == tokenize.NAME}


def test_no_module_of_the_rl_engine_names_planning_or_sb3():
    """Planning and SB3 run beside the engine; it reaches them only through the registry."""
    engine = ROOT / "sarl_cli" / "policy" / "engine"
    for path in sorted(engine.glob("*.py")):
        named = {n for n in code_names(path) if "plan" in n or "sb3" in n}
        assert not named, f"{path.name} names {sorted(named)}"
