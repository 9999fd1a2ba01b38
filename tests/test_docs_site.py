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
#: The names docs/guide/python-api.md uses beyond sarl_cli.__all__.
GUIDE_API = (
    "sarl_cli.repr.api.Representation",
    "sarl_cli.repr.api.Representation.encode",
    "sarl_cli.repr.api.Representation.encode_actions",
    "sarl_cli.repr.api.Representation.decode_actions",
    "sarl_cli.repr.api.Representation.transition_delta",
    "sarl_cli.repr.api.Representation.latent_dim",
    "sarl_cli.repr.api.Representation.action_dim",
    "sarl_cli.data.load.load_dataset",
    "sarl_cli.wrappers.LatentObservation",
    "sarl_cli.wrappers.LatentActions",
    "sarl_cli.wrappers.VectorLatentObservation",
    "sarl_cli.wrappers.VectorLatentActions",
    "sarl_cli.sb3.SarlExtractor",
)


def build(root: Path, site: Path) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)]
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run(command, cwd=root, capture_output=True, text=True, env=env)


def test_the_docs_site_builds_strictly(tmp_path):
    result = build(ROOT, tmp_path / "site")
    assert result.returncode == 0, result.stderr
    site = tmp_path / "site"
    decisive = (site / "results" / "decisive.html").read_text()
    figure = "figures-decisive/curves-maze5-distractors.png"
    assert "Reproduction results" in decisive and f'src="{figure}"' in decisive
    assert (site / "results" / figure).exists()
    # the five claims' page links each deciding report's page, not its file
    claims = (site / "results" / "index.html").read_text()
    assert 'href="robot.html"' in claims and "RESULTS-robot.md" not in claims.split("<h2")[1]
    cli = (site / "reference" / "cli.html").read_text()
    for command in ("collect", "fit-repr", "fit-policy", "reproduce", "--seed-list"):
        assert command in cli
    api = (site / "reference" / "api.html").read_text()
    for name in sarl_cli.__all__:
        assert name == "__version__" or f"{name}" in api, name
    # what the guide's Python API page uses, each with its own entry
    for name in GUIDE_API:
        assert f'id="{name}"' in api, name
    # docstrings cross-reference in mkdocstrings' syntax: a Sphinx role would show as text
    for role in (":class:", ":func:", ":meth:", ":attr:", ":mod:", ":data:"):
        assert role not in api, role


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


def test_a_broken_link_a_page_off_the_nav_or_a_gone_api_name_fails_the_build(docs_copy):
    """One build with a link to a missing page, a missing anchor and a page off the nav: each
    is named; another with an API name that no longer exists."""
    stages = docs_copy / "docs" / "guide" / "stages.md"
    stages.write_text(
        stages.read_text()
        + "\nSee [the gone page](gone.md) and [a gone section](guarantees.md#no-such-section).\n"
    )
    (docs_copy / "docs" / "orphan.md").write_text("# An orphan\n")
    result = build(docs_copy, docs_copy / "site")
    assert result.returncode != 0
    for named in ("gone.md", "no-such-section", "orphan.md"):
        assert named in result.stderr, (named, result.stderr)
    (docs_copy / "docs" / "orphan.md").unlink()
    stages.write_text(stages.read_text().rsplit("\nSee [the gone page]", 1)[0] + "\n")
    api = docs_copy / "docs" / "reference" / "api.md"
    api.write_text(api.read_text() + "\n::: sarl_cli.wrappers.no_such_name\n")
    result = build(docs_copy, docs_copy / "site")
    assert result.returncode != 0 and "no_such_name" in result.stderr, result.stderr


def guide_imports() -> set[str]:
    """Every ``sarl_cli`` name the guide's Python examples import or call as an attribute."""
    import ast
    import re

    names = set()
    for page in sorted((ROOT / "docs" / "guide").glob("*.md")):
        for block in re.findall(r"```python\n(.*?)```", page.read_text(), re.S):
            try:
                tree = ast.parse(block)
            except SyntaxError:  # a fragment, not a program
                continue
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("sarl_cli"):
                    names.update(f"{node.module}.{alias.name}" for alias in node.names)
                elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                    if node.value.id == "sarl_cli":
                        names.add(f"sarl_cli.{node.attr}")
    return names


def test_every_class_and_function_the_guide_imports_is_in_the_api_reference():
    """A public class or function the guide's examples take from sarl is documented where it
    is defined (or under a documented parent), so a reader can look it up."""
    import importlib
    import inspect
    import re

    documented = set(re.findall(r"^::: (\S+)", (ROOT / "docs/reference/api.md").read_text(), re.M))
    names = guide_imports()
    assert "sarl_cli.make_env" in names or "sarl_cli.wrappers.make_env" in names  # it reads code
    missing = []
    for name in sorted(names):
        module, _, attr = name.rpartition(".")
        obj = getattr(importlib.import_module(module), attr)
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue  # modules and constants: no API entry of their own
        where = f"{obj.__module__}.{obj.__qualname__}"
        if not any(where == d or where.startswith(d + ".") for d in documented):
            missing.append(f"{name} ({where})")
    assert not missing, f"used in docs/guide but not in docs/reference/api.md: {missing}"
