"""Saving figures: PNG and PDF side by side, written atomically, with a JSON note of inputs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sarl_cli.atomic import atomic_output, check_writable  # noqa: E402


def save_figure(fig, stem: Path, inputs: dict[str, Any], force: bool) -> list[Path]:
    """Write ``stem.png``, ``stem.pdf`` and ``stem.json`` (what the figure was drawn from)."""
    paths = [stem.with_name(stem.name + suffix) for suffix in (".png", ".pdf", ".json")]
    for path in paths:
        check_writable(path, force)
    for path in paths[:2]:
        with atomic_output(path, force) as tmp:
            fig.savefig(tmp, format=path.suffix[1:], bbox_inches="tight", dpi=150)
    with atomic_output(paths[2], force) as tmp:
        tmp.write_text(json.dumps(inputs, indent=2, sort_keys=True) + "\n")
    plt.close(fig)
    return paths
