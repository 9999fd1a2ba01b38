"""The README runs as written: its Quickstart commands, then its Python snippets in order.

The commands get tiny sizes appended (the README's own sizes take minutes); everything else,
paths and defaults included, is exactly what a new user types.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

from typer.testing import CliRunner

from sarl_cli.cli import app

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
#: Appended to each command (a later option overrides an earlier one).
TINY = {
    "collect": ["--samples", "400"],
    "fit-repr": ["--epochs", "1"],
    "fit-policy": ["--steps", "300", "--eval-every", "150", "--set", "start_steps=100"],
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
    snippets = re.findall(r"```python\n(.*?)```", README, re.S)
    assert len(snippets) >= 3
    namespace: dict = {}
    for snippet in snippets:
        exec(compile(snippet, "README.md", "exec"), namespace)
    assert namespace["policy"].act(namespace["frames"][0]) in range(4)
    assert repr(namespace["rep"]).startswith("Representation(method='sarl'")


def test_the_readme_states_scales_and_verdicts_as_generated():
    """The README's scales (with their costs) and claims (with their verdicts) are generated
    blocks: stated by hand, one would drift from its scale file or report."""
    from sarl_cli.experiments.summary import blocks, stated_blocks

    root = Path(__file__).resolve().parents[1]
    stated = stated_blocks(README)
    for name, generated in blocks(root).items():
        assert stated[name] == generated, f"run python examples/sync_readme.py ({name})"


def test_every_interval_the_readme_quotes_is_in_a_report():
    """A statistic with its interval in the README must be one a committed report states."""
    root = Path(__file__).resolve().parents[1]

    def plain(text: str) -> str:  # one minus sign, one space: a line break is not a change
        return re.sub(r"\s+", " ", text.replace("−", "-"))

    reports = plain("".join(p.read_text() for p in (root / "examples").glob("RESULTS*.md")))
    quoted = re.findall(r"[−+-]?\d+\.\d+ \[95% CI [^\]]+\]", README)
    for statistic in quoted:
        assert plain(statistic) in reports, statistic
