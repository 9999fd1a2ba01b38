"""The README and the guide run as written: the Quickstart's commands, then the guide's Python
snippets in order; and the numbers they state are generated or quoted from a report.

The commands get tiny sizes appended (the README's own sizes take minutes); everything else,
paths and defaults included, is exactly what a new user types.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

from typer.testing import CliRunner

from sarl_cli.cli import app

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
GUIDE = ROOT / "docs" / "guide"
#: The guide's pages with Python snippets, in the order they build on each other.
SNIPPET_PAGES = ("planning.md", "environments.md", "your-env.md", "python-api.md")
#: Appended to each command (a later option overrides an earlier one).
TINY = {
    "collect": ["--samples", "400"],
    "fit-repr": ["--epochs", "1"],
    # in one process: worker processes are the policy tests' to check
    "fit-policy": "--steps 300 --eval-every 150 --set start_steps=100 --workers 1".split(),
}


def quickstart_commands() -> list[list[str]]:
    section = README.split("## Quickstart\n", 1)[1].split("\n## ", 1)[0]
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", section, re.S):
        for line in block.splitlines():
            for command in line.split("#", 1)[0].split("&&"):
                words = shlex.split(command)
                if words:
                    assert words[0] == "sarl", line
                    words = [w if w != "10" else "2" for w in words[1:]]  # --seeds 10 -> 2
                    commands.append(words + TINY.get(words[0], []))
    return commands


def test_quickstart_then_every_python_snippet(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    commands = quickstart_commands()
    assert [c[0] for c in commands][:3] == ["collect", "fit-repr", "plot"]
    for command in commands:
        result = CliRunner().invoke(app, command)
        assert result.exit_code == 0, (command, result.output)
    namespace: dict = {}
    for page in SNIPPET_PAGES:
        snippets = re.findall(r"```python\n(.*?)```", (GUIDE / page).read_text(), re.S)
        assert snippets, page
        for snippet in snippets:
            exec(compile(snippet, f"docs/guide/{page}", "exec"), namespace)
    assert namespace["policy"].act(namespace["frames"][0]) in range(4)
    assert repr(namespace["rep"]).startswith("Representation(method='sarl'")


def test_the_readme_and_guide_state_scales_and_verdicts_as_generated():
    """The scales (with their costs) and claims (with their verdicts) are generated blocks:
    stated by hand, one would drift from its scale file or report."""
    from sarl_cli.experiments.summary import SYNCED, blocks, stated_blocks

    assert stated_blocks(README)["claims"] is not None
    for path in SYNCED:
        generated = blocks(ROOT, path)
        for name, stated in stated_blocks((ROOT / path).read_text()).items():
            if stated is not None:
                assert stated == generated[name], f"run python examples/sync_readme.py ({path})"


def test_every_interval_the_docs_quote_is_in_a_report():
    """A statistic with its interval in the README or the guide must be one a committed report
    states (the results pages include the reports, so they are not searched)."""

    def plain(text: str) -> str:  # one minus sign, one space: a line break is not a change
        return re.sub(r"\s+", " ", text.replace("−", "-"))

    reports = plain("".join(p.read_text() for p in (ROOT / "examples").glob("RESULTS*.md")))
    for page in [ROOT / "README.md", *GUIDE.glob("*.md")]:
        quoted = re.findall(r"[−+-]?\d+\.\d+ \[95% CI [^\]]+\]", page.read_text())
        for statistic in quoted:
            assert plain(statistic) in reports, (page.name, statistic)


def test_the_claims_report_is_as_generated_from_the_deciding_reports():
    from sarl_cli.experiments.summary import CLAIMS_REPORT, claims_report

    stated = (ROOT / CLAIMS_REPORT).read_text()
    assert stated == claims_report(ROOT), "run python examples/sync_readme.py"
