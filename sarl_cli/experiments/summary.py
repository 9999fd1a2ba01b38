"""The README's generated blocks: the scales with their costs (from the scale files) and where
each claim stands (from the committed report of the scale that decides it), so no number or
verdict is copied into the README by hand. ``examples/sync_readme.py`` rewrites the blocks;
a test fails when they disagree with what this module generates."""

from __future__ import annotations

import re
from pathlib import Path

from sarl_cli.experiments.claims import CLAIMS
from sarl_cli.experiments.scale import load_scale, scale_names

BEGIN, END = "<!-- generated: {name} (examples/sync_readme.py) -->", "<!-- end: {name} -->"


def committed_report(scale: str) -> str:
    """The committed report of a scale, relative to the repository's root."""
    return "examples/RESULTS.md" if scale == "decisive" else f"examples/RESULTS-{scale}.md"


def scales_table() -> str:
    rows = ["| scale | envs | policy seeds | cost |", "|---|---|---|---|"]
    for name in scale_names():
        scale = load_scale(name)
        envs = ", ".join(scale.envs)
        rows.append(f"| `{name}` | {envs} | {scale.policy_seeds} | {scale.cost} |")
    return "\n".join(rows)


def claim_verdict(report: str, number: int, text: str) -> str:
    """The verdict a report gives claim ``number`` (its list item ``N. **text: verdict.**``)."""
    found = re.search(rf"^{number}\. \*\*{re.escape(text)}: (.+?)\.\*\*", report, re.M)
    return found.group(1) if found else "not in the report"


def claims_table(root: Path) -> str:
    rows = ["| claim | verdict | decided by |", "|---|---|---|"]
    for claim in CLAIMS:
        path = committed_report(claim.decided_by)
        report = (root / path).read_text() if (root / path).exists() else ""
        verdict = claim_verdict(report, claim.number, claim.text)
        rows.append(f"| {claim.number}. {claim.text} | {verdict} | [{path}]({path}) |")
    return "\n".join(rows)


def blocks(root: Path) -> dict[str, str]:
    return {"scales": scales_table(), "claims": claims_table(root)}


def block_pattern(name: str) -> re.Pattern:
    begin, end = BEGIN.format(name=name), END.format(name=name)
    return re.compile(re.escape(begin) + r"\n(?:(.*?)\n)?" + re.escape(end), re.S)


def stated_blocks(readme: str) -> dict[str, str | None]:
    """What the README states in each generated block (None where it has no such block)."""
    found = {}
    for name in ("scales", "claims"):
        match = block_pattern(name).search(readme)
        found[name] = (match.group(1) or "") if match else None
    return found


def synced(readme: str, root: Path) -> str:
    """The README with every generated block rewritten from its sources."""
    for name, content in blocks(root).items():
        block = f"{BEGIN.format(name=name)}\n{content}\n{END.format(name=name)}"
        readme = block_pattern(name).sub(lambda _, block=block: block, readme)
    return readme
