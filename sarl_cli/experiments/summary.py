"""The README's and the docs' generated blocks: the scales with their costs (from the scale
files), where each claim stands (from the committed report of the scale that decides it), the
gallery of committed figures, and the method pages' blocks (:mod:`.method_pages`), so no
number or verdict is copied by hand. ``examples/sync_readme.py`` rewrites the blocks; a test
fails when they disagree with what this module generates."""

from __future__ import annotations

import json
import re
from pathlib import Path

from sarl_cli.experiments.claims import CLAIMS, committed_report
from sarl_cli.experiments.method_pages import (
    METHOD_PAGES,
    method_cost,
    method_metrics,
    method_of,
    methods_table,
)
from sarl_cli.experiments.report_text import (
    census,
    claim_item,
    made_of_lines,
    provenance,
    report_link,
    seeding,
)
from sarl_cli.experiments.scale import load_scale, scale_names

BEGIN, END = "<!-- generated: {name} (examples/sync_readme.py) -->", "<!-- end: {name} -->"
#: The page of every committed figure.
GALLERY = "docs/results/gallery.md"
#: The files with generated blocks, relative to the repository's root.
SYNCED = (
    "README.md",
    "docs/guide/reproducing.md",
    "docs/index.md",
    "docs/methods/index.md",
    *METHOD_PAGES.values(),
    GALLERY,
)
#: The one report of the five claims, each with its deciding scale's verdict.
CLAIMS_REPORT = "examples/RESULTS.md"


def scales_table() -> str:
    rows = ["| scale | envs | policy seeds | cost |", "|---|---|---|---|"]
    for name in scale_names():
        scale = load_scale(name)
        envs = ", ".join(scale.envs)
        rows.append(f"| `{name}` | {envs} | {scale.policy_seeds} | {scale.cost} |")
    return "\n".join(rows)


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


#: The generated blocks' names, in the order a file may state them.
BLOCK_NAMES = ("scales", "claims", "methods", "method-metrics", "method-cost", "gallery")
#: What each figure kind shows, for its caption.
FIGURE_KINDS = {
    "pca": "PCA of the latent states of the five methods, coloured by reward",
    "actions": "PCA of sarl's latent actions, coloured by action",
    "transitions": "PCA of sarl's latent transitions, coloured by action",
    "curves": "learning curves: the best 3 seeds (the paper's statistic) beside all seeds",
    "compare": "PCA of the latent states, one panel per representation",
}


def gallery(root: Path) -> str:
    """Every committed figure, by report: its image and what it shows (from its JSON note)."""
    sections = []
    for folder in sorted((root / "examples").glob("figures-*")):
        report = folder.name.removeprefix("figures-")
        lines = [f"### [{report}]({report}.md)"]
        for png in sorted(folder.glob("*.png")):
            note = png.with_suffix(".json")
            kind = json.loads(note.read_text()).get("figure", "") if note.exists() else ""
            what = FIGURE_KINDS.get(kind, kind or "figure")
            lines += [f"![{png.stem}]({folder.name}/{png.name})", f"*`{png.stem}`: {what}.*"]
        sections.append("\n\n".join(lines))
    return "\n\n".join(sections)


def blocks(root: Path, where: str = "README.md") -> dict[str, str]:
    """Each generated block as the file ``where`` (relative to ``root``) states it: the scales
    and claims anywhere, the methods table on the methods' index, a method's metrics and cost
    on its page."""
    found = {"scales": scales_table(), "claims": claims_table(root, where)}
    if where == "docs/methods/index.md":
        found["methods"] = methods_table(where)
    if where == GALLERY:
        found["gallery"] = gallery(root)
    method = method_of(where)
    if method is not None:
        found["method-metrics"] = method_metrics(root, method, where)
        found["method-cost"] = method_cost(root, method, where)
    return found


def block_pattern(name: str) -> re.Pattern:
    begin, end = BEGIN.format(name=name), END.format(name=name)
    return re.compile(re.escape(begin) + r"\n(?:(.*?)\n)?" + re.escape(end), re.S)


def stated_blocks(readme: str) -> dict[str, str | None]:
    """What a file states in each generated block (None where it has no such block)."""
    found = {}
    for name in BLOCK_NAMES:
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
