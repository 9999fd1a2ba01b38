"""mkdocs hook: publish the committed reports' figures beside the results pages that include
the reports, so a report's relative image links (``figures/pca-maze6.png``) resolve as they do
beside ``examples/RESULTS.md``, without a copy of either in ``docs/``."""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def on_files(files, config):
    for folder in sorted(EXAMPLES.glob("figures*")):
        for png in sorted(folder.glob("*.png")):
            uri = f"results/{folder.name}/{png.name}"
            files.append(File.generated(config, uri, abs_src_path=str(png)))
    return files
