"""The README's and the guide's generated blocks: the scales with their costs (from the scale
files) and where each claim stands (from the committed report of the scale that decides it),
so no number or verdict is copied by hand. ``examples/sync_readme.py`` rewrites the blocks; a
test fails when they disagree with what this module generates."""

from __future__ import annotations

import os
import re
from pathlib import Path

from sarl_cli.experiments.claims import CLAIMS, committed_report
from sarl_cli.experiments.scale import load_scale, scale_names

BEGIN, END = "<!-- generated: {name} (examples/sync_readme.py) -->", "<!-- end: {name} -->"
#: The files with generated blocks, relative to the repository's root.
SYNCED = ("README.md", "docs/guide/reproducing.md")


#: The one report of the five claims, each with its deciding scale's verdict.
CLAIMS_REPORT = "examples/RESULTS.md"


def scales_table() -> str:
    rows = ["| scale | envs | policy seeds | cost |", "|---|---|---|---|"]
    for name in scale_names():
        scale = load_scale(name)
        envs = ", ".join(scale.envs)
        rows.append(f"| `{name}` | {envs} | {scale.policy_seeds} | {scale.cost} |")
    return "\n".join(rows)


def claim_item(report: str, number: int, text: str) -> tuple[str, str]:
    """The verdict and evidence a report gives claim ``number`` (its list item
    ``N. **text: verdict.** evidence``); ``("not in the report", "")`` where it has none."""
    item = rf"^{number}\. \*\*{re.escape(text)}: (.+?)\.\*\* ?(.*)$"
    found = re.search(item, report, re.M)
    return (found.group(1), found.group(2)) if found else ("not in the report", "")


def report_link(scale: str, where: str) -> str:
    """The link to a scale's report from ``where``: the committed file from the README, the
    docs site's results page (which includes it) from a docs page."""
    if where.startswith("docs/"):
        depth = where.count("/") - 1
        return "../" * depth + f"results/{scale}.md"
    return os.path.relpath(committed_report(scale), Path(where).parent)


def claims_table(root: Path, where: str = "README.md") -> str:
    rows = ["| claim | verdict | decided by |", "|---|---|---|"]
    for claim in CLAIMS:
        path = committed_report(claim.decided_by)
        report = (root / path).read_text() if (root / path).exists() else ""
        verdict = claim_item(report, claim.number, claim.text)[0]
        link = report_link(claim.decided_by, where)
        path = link if where.startswith("examples/") else path
        rows.append(f"| {claim.number}. {claim.text} | {verdict} | [{path}]({link}) |")
    return "\n".join(rows)


def section(report: str, title: str) -> str:
    """The text of a report's ``## title`` section ("" where it has none)."""
    found = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", report, re.M | re.S)
    return found.group(1) if found else ""


def made_of_lines(report: str, envs: tuple[str, ...]) -> list[str]:
    """The control readings a report gives for ``envs`` (its "What each contradiction is
    made of" items, ``- env, ...``)."""
    lines = section(report, "What each contradiction is made of").splitlines()
    return [line for line in lines if any(line.startswith(f"- {env}") for env in envs)]


def provenance(report: str) -> str:
    """Who wrote a report, when, on which machine, and from which artifacts: its first line
    after the title, up to where it turns to the work folder."""
    lines = [line for line in report.splitlines()[1:] if line.strip()]
    return lines[0].split(" Every number is read")[0] if lines else "not written yet."


def seeding(report: str) -> str:
    """A report's sentence on its representation seeds ("" where it has none)."""
    found = re.search(r"^Representations: (.+?\.) Policies:", report, re.M)
    return f"Representations: {found.group(1)}" if found else ""


def census(report: str) -> str:
    """A report's code census in one sentence: how many of its artifacts its own code made."""
    counts = re.findall(r"^- `.+` \((this code|equivalent|\*\*other code\*\*)[^`]*\): (\d+)$",
                        report, re.M)  # fmt: skip
    if not counts:
        return "It has no code census (it was written before reports recorded the code)."
    ours = sum(int(n) for kind, n in counts if kind == "this code")
    same = sum(int(n) for kind, n in counts if kind == "equivalent")
    total = sum(int(n) for _, n in counts)
    return (
        f"Of its {total} artifacts the report's own code made {ours}, and {same} more ran "
        "modules unchanged in it; it names the others and what differs."
    )


def claims_report(root: Path) -> str:
    """``examples/RESULTS.md``: each claim once, with the verdict, evidence and control
    readings of the committed report of the scale that decides it, then how each of those
    reports was made."""
    out = [
        "# Where the paper's five claims stand",
        "",
        "Each claim once, as the committed report of the scale that decides it states it. "
        "`python examples/sync_readme.py` writes this file from those reports, and a test "
        "fails when the two disagree: nothing here is typed by hand. A report of another "
        "scale that runs a claim's envs reads them at its own sizes and does not decide it.",
        "",
        claims_table(root, CLAIMS_REPORT),
    ]
    deciding: dict[str, str] = {}
    for claim in CLAIMS:
        path = committed_report(claim.decided_by)
        report = (root / path).read_text() if (root / path).exists() else ""
        deciding[claim.decided_by] = report
        verdict, evidence = claim_item(report, claim.number, claim.text)
        link = f"[{Path(path).name}]({report_link(claim.decided_by, CLAIMS_REPORT)})"
        out += ["", f"## {claim.number}. {claim.text}", ""]
        out += [f"**{verdict}** at `--scale {claim.decided_by}` ({link}). {evidence}".rstrip()]
        if verdict.startswith("contradicted"):
            out += ["", "What the contradiction is made of (the controls):", ""]
            out += made_of_lines(report, claim.envs) or [f"- the controls are not in {link} yet."]
    out += ["", "## How each deciding report was made"]
    for scale, report in deciding.items():
        name = Path(committed_report(scale)).name
        lines = (provenance(report), seeding(report), census(report))
        out += [
            "",
            f"[{name}]({report_link(scale, CLAIMS_REPORT)}): " + " ".join(filter(None, lines)),
        ]
    return "\n".join(out) + "\n"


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
