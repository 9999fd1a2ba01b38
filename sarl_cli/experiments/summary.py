"""The README's and the guide's generated blocks: the scales with their costs (from the scale
files) and where each claim stands (from the committed report of the scale that decides it),
so no number or verdict is copied by hand. ``examples/sync_readme.py`` rewrites the blocks; a
test fails when they disagree with what this module generates."""

from __future__ import annotations

import re
from pathlib import Path

from sarl_cli.experiments.claims import CLAIMS
from sarl_cli.experiments.scale import load_scale, scale_names

BEGIN, END = "<!-- generated: {name} (examples/sync_readme.py) -->", "<!-- end: {name} -->"
#: The files with generated blocks, relative to the repository's root.
SYNCED = ("README.md", "docs/guide/reproducing.md")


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


def report_link(scale: str, where: str) -> str:
    """The link to a scale's report from ``where``: the committed file from the README, the
    docs site's results page (which includes it) from a docs page."""
    if where.startswith("docs/"):
        depth = where.count("/") - 1
        return "../" * depth + f"results/{scale}.md"
    return committed_report(scale)


def claims_table(root: Path, where: str = "README.md") -> str:
    rows = ["| claim | verdict | decided by |", "|---|---|---|"]
    for claim in CLAIMS:
        path = committed_report(claim.decided_by)
        report = (root / path).read_text() if (root / path).exists() else ""
        verdict = claim_verdict(report, claim.number, claim.text)
        link = report_link(claim.decided_by, where)
        rows.append(f"| {claim.number}. {claim.text} | {verdict} | [{path}]({link}) |")
    return "\n".join(rows)


def blocks(root: Path, where: str = "README.md") -> dict[str, str]:
    """Each generated block as the file ``where`` (relative to ``root``) states it."""
    return {"scales": scales_table(), "claims": claims_table(root, where)}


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


def synced(text: str, root: Path, where: str = "README.md") -> str:
    """The file ``where`` with every generated block rewritten from its sources."""
    readme = text
    for name, content in blocks(root, where).items():
        block = f"{BEGIN.format(name=name)}\n{content}\n{END.format(name=name)}"
        readme = block_pattern(name).sub(lambda _, block=block: block, readme)
    return readme
