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


def test_the_docs_pages_with_results_state_them_as_generated_blocks():
    """The home page states the claims, the methods' index its table, each method page its
    metrics, command and cost per epoch, all as generated blocks (the test above holds each to
    what is generated)."""
    from sarl_cli.experiments.method_pages import METHOD_PAGES
    from sarl_cli.experiments.summary import stated_blocks

    assert stated_blocks((ROOT / "docs" / "index.md").read_text())["claims"]
    assert stated_blocks((ROOT / "docs" / "methods" / "index.md").read_text())["methods"]
    for method, page in METHOD_PAGES.items():
        stated = stated_blocks((ROOT / page).read_text())
        assert stated["method-metrics"] and stated["method-cost"], page
        assert f"fit-repr --method {method} " in stated["method-metrics"], page
        assert "(../results/decisive.md#" in stated["method-metrics"], page


def test_a_method_page_goes_stale_when_its_report_or_the_notes_change(tmp_path):
    """A number changed in the committed report, or in the measured epoch table, changes the
    method page's block: the test above then fails until sync_readme.py is run."""
    import shutil

    from sarl_cli.experiments.claims import committed_report
    from sarl_cli.experiments.method_pages import PERFORMANCE_NOTES
    from sarl_cli.experiments.summary import blocks

    report, notes = committed_report("decisive"), PERFORMANCE_NOTES
    for path in (report, notes):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / path, tmp_path / path)
    page = "docs/methods/sarl.md"
    before = blocks(tmp_path, page)
    for name in ("method-metrics", "method-cost"):
        assert before[name] == blocks(ROOT, page)[name]
    metrics, cost = before["method-metrics"], before["method-cost"]
    row = next(line for line in metrics.splitlines() if line.startswith("| maze6 |"))
    cell = row.split("|")[2].strip()  # sarl's maze6 hits_at_1, as the report states it
    text = (tmp_path / report).read_text()
    assert f"| sarl | {cell} |" in text
    (tmp_path / report).write_text(text.replace(f"| sarl | {cell} |", "| sarl | 0.123 ± 0.456 |"))
    seconds = cost.split(" s per epoch")[0].strip("*")
    lines = (tmp_path / notes).read_text().splitlines()
    lines = [re.sub(rf"^sarl(\s+){re.escape(seconds)}", r"sarl\g<1>99.9", x) for x in lines]
    (tmp_path / notes).write_text("\n".join(lines))
    after = blocks(tmp_path, page)
    assert "| maze6 | 0.123 ± 0.456 |" in after["method-metrics"]
    assert after["method-cost"].startswith("**99.9 s per epoch**")
