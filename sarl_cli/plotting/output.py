"""Saving figures: PNG and PDF side by side, written atomically, with a JSON note of inputs.

Each file carries a sarl marker (the PNG's ``Software`` text, the PDF's ``Creator``, the note's
``format``), which is what lets ``--force`` tell a sarl figure from a file of the same name.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sarl_cli.atomic import (  # noqa: E402
    ArtifactKind,
    atomic_output,
    check_writable,
    json_marked,
)
from sarl_cli.version import __version__  # noqa: E402

NOTE_FORMAT = "sarl.figure"
#: suffix -> (the file's magic bytes, the marker sarl writes into it)
_MARKERS = {".png": (b"\x89PNG", b"Software\x00sarl "), ".pdf": (b"%PDF", b"(sarl ")}


def _is_sarl_image(path: Path) -> bool:
    magic, marker = _MARKERS[path.suffix]
    try:
        data = path.read_bytes()
    except OSError:
        return False
    return data.startswith(magic) and marker in data


FIGURE_IMAGE = ArtifactKind("a sarl figure", False, _is_sarl_image)
FIGURE_NOTE = ArtifactKind(
    "a sarl figure's JSON note", False, lambda path: json_marked(path, "format", NOTE_FORMAT)
)


def save_figure(
    fig, stem: Path, inputs: dict[str, Any], force: bool, input_paths: Iterable[Path] = ()
) -> list[Path]:
    """Write ``stem.png``, ``stem.pdf`` and ``stem.json`` (what the figure was drawn from).

    ``input_paths`` are the artifacts the figure was drawn from, which it must never replace.
    """
    from sarl_cli.provenance import code_version

    input_paths = list(input_paths)
    paths = [stem.with_name(stem.name + suffix) for suffix in (".png", ".pdf", ".json")]
    outputs = list(zip(paths, [FIGURE_IMAGE, FIGURE_IMAGE, FIGURE_NOTE], strict=True))
    for path, kind in outputs:
        check_writable(path, force, kind, input_paths)
    marks = {
        ".png": {"Software": f"sarl {__version__}"},
        ".pdf": {"Creator": f"sarl {__version__}"},
    }
    note = {"format": NOTE_FORMAT, "sarl_version": __version__, "code": code_version(), **inputs}
    # All three are written in full before any is renamed into place: a failed write
    # publishes none, so a figure never sits beside another run's note.
    try:
        with ExitStack() as stack:
            tmps = [stack.enter_context(atomic_output(path, force, kind)) for path, kind in outputs]
            for path, tmp in zip(paths[:2], tmps[:2], strict=True):
                fig.savefig(
                    tmp,
                    format=path.suffix[1:],
                    bbox_inches="tight",
                    dpi=150,
                    metadata=marks[path.suffix],
                )
            tmps[2].write_text(json.dumps(note, indent=2, sort_keys=True) + "\n")
    finally:
        plt.close(fig)  # also when saving failed: pyplot keeps figures until closed
    return paths
