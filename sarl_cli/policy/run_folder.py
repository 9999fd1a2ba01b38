"""The policy run-folder layout, owned here: every reader and writer imports these names.

A run folder (``runs/policy/<env>-<algo>-<repr method>/``) holds one ``seed-<k>/`` folder per
seed, each with ``checkpoint.pt`` (+ its JSON sidecar), ``episodes.jsonl`` and ``evals.jsonl``,
and with ``--tensorboard`` a ``tensorboard/seed-<k>/`` folder of each seed's events.
The checkpoint's ``progress`` says how many log lines it covers; lines past that were written by
a run killed between logging and checkpointing, and readers ignore them.
"""

from __future__ import annotations

import re
from pathlib import Path

from sarl_cli.atomic import ArtifactKind
from sarl_cli.checkpoint import checkpoint_kind, sidecar_path
from sarl_cli.errors import OutputExistsError

CHECKPOINT = "checkpoint.pt"
EPISODES = "episodes.jsonl"
EVALS = "evals.jsonl"
#: The run folder's TensorBoard events (``--tensorboard``), one subfolder per seed.
TENSORBOARD = "tensorboard"
SEED_FILES = (CHECKPOINT, sidecar_path(Path(CHECKPOINT)).name, EPISODES, EVALS)
_SEED_FOLDER = re.compile(r"seed-(\d+)")
#: Hidden temporaries of atomic writes, and seed folders set aside by --force.
_HIDDEN_OF_OURS = re.compile(r"\.(seed-\d+|" + "|".join(map(re.escape, SEED_FILES)) + r")\..+")


def seed_folder(run: Path, seed: int) -> Path:
    return Path(run) / f"seed-{seed}"


def seed_folders(run: Path) -> list[Path]:
    """The run's seed folders, in seed order."""
    found = [p for p in Path(run).glob("seed-*") if _SEED_FOLDER.fullmatch(p.name) and p.is_dir()]
    return sorted(found, key=lambda p: int(p.name.split("-")[1]))


def _is_ours(entry: Path, allowed: tuple[str, ...]) -> bool:
    return entry.name in allowed or bool(_HIDDEN_OF_OURS.fullmatch(entry.name))


def is_seed_folder(path: Path) -> bool:
    """A folder holding only a seed's files, whose checkpoint, if any, is a policy one."""
    path = Path(path)
    if not path.is_dir() or any(not _is_ours(entry, SEED_FILES) for entry in path.iterdir()):
        return False
    checkpoint = path / CHECKPOINT
    return not checkpoint.exists() or checkpoint_kind("policy").recognises(checkpoint)


#: What ``sarl fit-policy --force`` may replace.
SEED_FOLDER = ArtifactKind("a sarl policy seed folder", True, is_seed_folder)


def _is_run_entry(name: str) -> bool:
    return bool(_SEED_FOLDER.fullmatch(name)) or name == TENSORBOARD


def check_run_folder(run: Path) -> None:
    """Refuse an existing ``--out`` that holds anything but seed folders (it is not ours)."""
    run = Path(run)
    if not run.exists():
        return
    if not run.is_dir():
        raise OutputExistsError(f"{run} is a file, not a policy run folder")
    foreign = sorted(
        entry.name
        for entry in run.iterdir()
        if not (_is_run_entry(entry.name) and entry.is_dir())
        and not _HIDDEN_OF_OURS.fullmatch(entry.name)
    )
    if foreign:
        raise OutputExistsError(
            f"{run} is not a policy run folder (it holds {', '.join(foreign[:3])}"
            f"{', ...' if len(foreign) > 3 else ''}); choose another --out"
        )
