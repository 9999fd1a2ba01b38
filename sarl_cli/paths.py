"""Default locations of the artifacts, relative to the folder a command runs in."""

from __future__ import annotations

from pathlib import Path

DATASET_DIR = Path("datasets")
REPR_DIR = Path("runs") / "repr"
POLICY_DIR = Path("runs") / "policy"
FIGURE_DIR = Path("figures")
