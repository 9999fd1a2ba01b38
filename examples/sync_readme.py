"""Rewrite README.md's generated blocks (the scales and their costs, where each claim stands)
from the scale files and the committed reports; run it after a report or a scale changes.

    python examples/sync_readme.py
"""

from __future__ import annotations

from pathlib import Path

from sarl_cli.experiments.summary import synced

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    readme = ROOT / "README.md"
    readme.write_text(synced(readme.read_text(), ROOT))
    print(f"rewrote the generated blocks of {readme}")
