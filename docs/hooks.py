"""mkdocs hook: publish the committed reports' figures beside the results pages that include
the reports, so a report's relative image links (``figures-decisive/pca-maze6.png``) resolve as
they do beside ``examples/RESULTS-decisive.md``, without a copy of either in ``docs/``; and point
a report's links to its sibling reports (``RESULTS-robot.md``) at their results pages."""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def on_files(files, config):
    for folder in sorted(EXAMPLES.glob("figures*")):
        for png in sorted(folder.glob("*.png")):
            uri = f"results/{folder.name}/{png.name}"
            files.append(File.generated(config, uri, abs_src_path=str(png)))
    return files


def on_page_markdown(markdown, page, config, files):
    """A results page's include of its report, done here so the report's links to its sibling
    reports can be pointed at their pages (``RESULTS-robot.md`` at ``robot.md``, ``RESULTS.md``
    at ``index.md``)."""
    if not page.file.src_uri.startswith("results/"):
        return markdown

    def report(found: re.Match) -> str:
        text = (EXAMPLES.parent / found.group(1)).read_text()
        text = re.sub(r"\]\(RESULTS-([a-z0-9-]+)\.md\)", r"](\1.md)", text)
        return text.replace("](RESULTS.md)", "](index.md)")

    return re.sub(r'^--8<-- "(examples/RESULTS[a-z0-9-]*\.md)"$', report, markdown, flags=re.M)
