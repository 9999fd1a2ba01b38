"""The documentation (the guide under docs/) quotes the code's numbers; these tests keep the two
in step."""

from __future__ import annotations

import re
from pathlib import Path

from sarl_cli.envs.maze_config import MAX_SIZE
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


def test_the_reproducing_guide_names_every_group_family():
    from sarl_cli.experiments.scale import GROUP_FAMILIES

    text = (GUIDE / "reproducing.md").read_text()
    assert [f for f in GROUP_FAMILIES if f"`{f}`" not in text] == []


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


DOCS = ROOT / "docs"
#: Pages a reader reads as prose: the guide, the notes, the reference and the home page (the
#: results pages only include the reports).
PROSE = sorted(p for p in DOCS.rglob("*.md") if p.parent.name != "results")
CODE_BLOCK = re.compile(r"^```.*?^```", re.M | re.S)
HEADING = re.compile(r"^#{1,6} (.+?)\s*$", re.M)
#: "see … below" / "see … above" within one clause (a sentence, or a parenthesis).
SEE = re.compile(r"\bsee\b(?P<what>[^.;:!?]{0,120}?)\b(?P<where>below|above)\b", re.I)


def _plain(title: str) -> str:
    return re.sub(r"\s+", " ", title.replace("`", "")).strip().lower()


def _slug(title: str) -> str:  # Python-Markdown's toc slugify, as mkdocs uses it
    return re.sub(r"[-\s]+", "-", re.sub(r"[^\w\s-]", "", _plain(title)))


def dangling_see_references(text: str) -> list[str]:
    """Each "see … below/above" in ``text`` that names no section of the page lying that way:
    a quoted title ("Frozen encoders in `fit-policy`") or a link to an anchor (#frozen-...)."""
    text = CODE_BLOCK.sub("", text)
    headings = [(m.start(), m.group(1)) for m in HEADING.finditer(text)]
    problems = []
    for ref in SEE.finditer(text):
        what, below = ref.group("what"), ref.group("where").lower() == "below"
        ahead = [title for at, title in headings if (at > ref.start()) == below]
        titles = re.findall(r'"([^"]+)"|“([^”]+)”', what)
        named = [_plain(a or b) in map(_plain, ahead) for a, b in titles]
        named += [a in map(_slug, ahead) for a in re.findall(r"\]\(#([\w-]+)\)", what)]
        if not named or not all(named):
            problems.append(re.sub(r"\s+", " ", ref.group(0)))
    return problems


def test_every_see_below_or_above_names_a_section_of_its_page():
    for page in PROSE:
        problems = dangling_see_references(page.read_text())
        assert not problems, (str(page.relative_to(ROOT)), problems)


def test_the_see_below_check_catches_what_it_should():
    page = '# A\n\nSee "B" below, and (see [b](#b) below).\n\n## `B`\n\nSee "A" above.\n'
    assert dangling_see_references(page) == []
    assert dangling_see_references("# A\n\nHits@1 0.18 (low by construction, see below).\n")
    assert dangling_see_references('# A\n\nSee "A" below.\n\n## B\n')  # A is above, not below
    assert dangling_see_references('## B\n\nSee "Frozen encoders" below.\n')  # not on the page
    assert dangling_see_references('## B\n\nSee "B" above.\n') == []


#: What belongs in docs/notes/, not in the guide: the state of the machines a measurement ran
#: on, and the project's own history with them. A generated block (the scales table, from
#: sarl_cli/experiments/scales/*.toml) is checked at its source, not here.
LAB_NOTEBOOK = re.compile(
    r"load average|\bload (of )?\d|\bdevelopment (CPU|machines?)\b|this project's machines"
    r"|\bbeen lent\b|none was available|no \w+(-only)? machine was at hand",
    re.I,
)
GENERATED = re.compile(r"<!-- generated: .*?<!-- end: \w+ -->", re.S)


def test_no_guide_page_reads_as_a_lab_notebook():
    for page in [ROOT / "README.md", DOCS / "index.md", *sorted(GUIDE.glob("*.md"))]:
        found = LAB_NOTEBOOK.findall(GENERATED.sub("", page.read_text()))
        assert not found, (page.name, found, "move machine notes to docs/notes/")


def test_the_lab_notebook_check_catches_what_it_should():
    for phrase in (
        "while other jobs kept its load average at 5.5",
        "39 minutes in fp32 under load 4-5.5",
        "on the AMX development CPU",
        "which this project's machines provide",
        "no GPU has been lent",
        "none was available when it was written",
        "no AVX2-only machine was at hand",
    ):
        assert LAB_NOTEBOOK.search(phrase), phrase
    assert not LAB_NOTEBOOK.search("the load on 2 CPU cores; the paper's loading scheme")


def _commands() -> dict:
    import typer

    from sarl_cli.cli import app

    return typer.main.get_command(app).commands


def test_no_help_text_points_at_a_readme_section():
    """The README is two screens; the guide is where --help may send a reader."""
    for name, command in _commands().items():
        for param in command.params:
            assert "README" not in (getattr(param, "help", None) or ""), (name, param.name)


def test_fit_repr_set_help_names_every_setting_without_its_own_option():
    from dataclasses import fields

    from sarl_cli.repr_config import ReprConfig

    command = _commands()["fit-repr"]
    options = {param.name for param in command.params}
    listed = re.findall(r"\w+", next(p for p in command.params if "--set" in p.opts).help)
    missing = [f.name for f in fields(ReprConfig) if f.name not in options | set(listed)]
    assert not missing, missing


def test_the_citation_names_this_version():
    import tomllib

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert f"version = {{{version}}}" in (GUIDE / "citing.md").read_text()


def layout_entries(page: str) -> dict[str, str]:
    """The code layout page's entries under ``sarl_cli/``: each top-level name (``cli.py``,
    ``policy/``) and the text of its entry, continuation lines included; a folder's subfolder
    indented under it (``    agents/``) is an entry of its own (``policy/agents/``)."""
    block = page.split("```\nsarl_cli/\n", 1)[1].split("```", 1)[0]
    entries: dict[str, str] = {}
    top = name = None
    for line in block.splitlines():
        if re.match(r"^  \S", line):
            top = name = line.split()[0]
            entries[name] = line
        elif re.match(r"^    [\w]+/\s", line) and top is not None:
            name = top + line.split()[0]
            entries[name] = line
        elif re.match(r"^\S", line):  # datasets/, benchmarks/: outside the package
            top = name = None
        elif name is not None:
            entries[name] += "\n" + line
    return entries


def modules_missing_from_layout(page: str, package: Path) -> list[str]:
    """The package's modules that the layout page does not name: a top-level module as an
    entry (or inside one, as ``sb3.py`` is in ``wrappers.py``'s), a module in a folder as
    ``name.py`` in its top folder's entry (``policy/plan.py`` as ``plan.py`` under
    ``policy/``)."""
    entries = layout_entries(page)
    top_level = "\n".join(text for name, text in entries.items() if not name.endswith("/"))
    missing = []
    for path in sorted(package.rglob("*.py")):
        relative = path.relative_to(package)
        if path.name.startswith("__"):
            continue
        if len(relative.parts) == 1:
            named = re.search(rf"(?<![\w/]){re.escape(path.name)}\b", top_level)
        elif len(relative.parts) == 3 and "/".join(relative.parts[:2]) + "/" in entries:
            text = entries["/".join(relative.parts[:2]) + "/"]
            named = re.search(rf"(?<![\w/]){re.escape(path.name)}\b", text)
        else:
            text = entries.get(relative.parts[0] + "/", "")
            inner = "/".join(relative.parts[1:])
            named = re.search(rf"(?<![\w]){re.escape(inner)}\b", text) or (
                len(relative.parts) == 2 and re.search(rf"(?<![\w/]){re.escape(path.name)}\b", text)
            )
        if not named:
            missing.append(str(relative))
    return missing


def test_the_layout_page_names_every_module_of_the_package():
    page = (ROOT / "docs" / "reference" / "layout.md").read_text()
    missing = modules_missing_from_layout(page, ROOT / "sarl_cli")
    assert not missing, f"docs/reference/layout.md does not name: {', '.join(missing)}"


def test_the_layout_check_catches_a_missing_module(tmp_path):
    package = tmp_path / "sarl_cli"
    (package / "policy").mkdir(parents=True)
    for name in ("__init__.py", "cli.py", "gone.py", "policy/__init__.py", "policy/plan.py"):
        (package / name).write_text("")
    (package / "policy" / "hidden.py").write_text("")
    page = (
        "```\nsarl_cli/\n  cli.py    the app; plan.py is not a top-level module\n"
        "  policy/   stage 3: plan.py (value iteration),\n            more.py\n"
        "datasets/   hidden.py is outside the package\n```\n"
    )
    assert modules_missing_from_layout(page, package) == ["gone.py", "policy/hidden.py"]
