"""The docs site builds strictly (`mkdocs build --strict`): every page in the nav, every link
and anchor found, every API name documented still there, the CLI reference generated from the
typer app, the reports included with their figures. Needs the `docs` extra (in `dev`)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings")

import sarl_cli  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def build(root: Path, site: Path) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)]
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run(command, cwd=root, capture_output=True, text=True, env=env)


def test_the_docs_site_builds_strictly(tmp_path):
    result = build(ROOT, tmp_path / "site")
    assert result.returncode == 0, result.stderr
    site = tmp_path / "site"
    decisive = (site / "results" / "decisive.html").read_text()
    assert "Reproduction results" in decisive and 'src="figures/pca-maze6.png"' in decisive
    assert (site / "results" / "figures" / "pca-maze6.png").exists()
    cli = (site / "reference" / "cli.html").read_text()
    for command in ("collect", "fit-repr", "fit-policy", "reproduce", "--seed-list"):
        assert command in cli
    api = (site / "reference" / "api.html").read_text()
    for name in sarl_cli.__all__:
        assert name == "__version__" or f"{name}" in api, name


@pytest.fixture
def docs_copy(tmp_path) -> Path:
    """The repository's docs, config and what the pages include, copied to break one thing."""
    copy = tmp_path / "repo"
    shutil.copytree(ROOT / "docs", copy / "docs")
    shutil.copy(ROOT / "mkdocs.yml", copy / "mkdocs.yml")
    (copy / "datasets").mkdir()
    shutil.copy(ROOT / "datasets" / "README.md", copy / "datasets" / "README.md")
    shutil.copytree(ROOT / "examples", copy / "examples", ignore=shutil.ignore_patterns("*.py"))
    return copy


@pytest.mark.parametrize(
    ("page", "addition", "named"),
    [
        ("guide/stages.md", "\nSee [the gone page](gone.md).\n", "gone.md"),
        ("guide/stages.md", "\nSee [a gone section](guarantees.md#no-such-section).\n", "no-such"),
        ("orphan.md", "# An orphan\n", "orphan.md"),
        ("reference/api.md", "\n::: sarl_cli.wrappers.no_such_name\n", "no_such_name"),
    ],
)
def test_a_broken_link_a_page_off_the_nav_or_a_gone_api_name_fails_the_build(
    docs_copy, page, addition, named
):
    path = docs_copy / "docs" / page
    path.write_text((path.read_text() if path.exists() else "") + addition)
    result = build(docs_copy, docs_copy / "site")
    assert result.returncode != 0 and named in result.stderr, result.stderr
