"""Which code made an artifact: recorded in every dataset, checkpoint and figure note.

``sarl_version`` alone never changes between commits, so it cannot tell a representation
trained before a change to the losses from one trained after it. :func:`code_version` adds a
SHA-256 of the ``sarl_cli`` sources that are running (the package's ``.py`` files, by path and
content), which names the code whether sarl runs from a git checkout or from an installed
wheel, and, from a checkout, the commit and whether ``sarl_cli/`` differs from it (``dirty``).
Two artifacts were made by the same code when their ``sources_sha256`` agree.

An artifact also records the ``modules`` it ran: each ``sarl_cli`` module loaded when it was
written, with a digest of its file. A long run spans commits; an artifact whose every module
is unchanged in the running code ran the same code as it would now (:func:`equivalence`), and
one whose modules changed names them, so a reader can judge the difference.
"""

from __future__ import annotations

import functools
import hashlib
import subprocess
import sys
from pathlib import Path
from typing import Any

from sarl_cli.version import __version__

PACKAGE_DIR = Path(__file__).resolve().parent
#: How long a git call may take before provenance does without it (a stuck network mount).
GIT_TIMEOUT_S = 5


def sources_sha256(package: Path = PACKAGE_DIR) -> str:
    """``sha256:`` of every ``.py`` file under ``package``, by relative path and bytes."""
    return _sources(_file_hashes(package))


def _file_hashes(package: Path) -> dict[str, str]:
    return {
        path.relative_to(package).as_posix(): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(package.rglob("*.py"))
    }


def _sources(hashes: dict[str, str]) -> str:
    digest = hashlib.sha256()
    for name, file_hash in hashes.items():
        digest.update(name.encode() + b"\0")
        digest.update(bytes.fromhex(file_hash))
    return "sha256:" + digest.hexdigest()


@functools.cache
def started_with() -> dict[str, Any]:
    """The package's files and git state as this process found them, taken once: every
    artifact it writes names the code it started with, even when the checkout changes under
    a long run (``sarl`` takes it as a command starts)."""
    return {"files": _file_hashes(PACKAGE_DIR), "git": git_state()}


def _git(root: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(root), *args],
            capture_output=True,
            text=True,
            timeout=GIT_TIMEOUT_S,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_state(package: Path = PACKAGE_DIR) -> dict[str, Any] | None:
    """``{"git_commit", "git_dirty"}`` when ``package`` is tracked in a git checkout, else None
    (an installed wheel, or no git on the machine)."""
    root = package.parent
    if _git(root, "ls-files", "--error-unmatch", "--", f"{package.name}/__init__.py") is None:
        return None
    commit = _git(root, "rev-parse", "HEAD")
    status = _git(root, "status", "--porcelain", "--", package.name)
    if commit is None or status is None:
        return None
    return {"git_commit": commit, "git_dirty": bool(status)}


@functools.cache
def code_version() -> dict[str, Any]:
    """The running code: ``sarl_version``, ``sources_sha256``, and from a git checkout
    ``git_commit`` and ``git_dirty``, as the process started with them (:func:`started_with`),
    so artifacts made by one command all name the code it started with."""
    start = started_with()
    return {"sarl_version": __version__, "sources_sha256": _sources(start["files"]),
            **(start["git"] or {})}  # fmt: skip


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def module_digests(package: Path = PACKAGE_DIR) -> dict[str, str]:
    """``{relative path: digest}`` of every ``sarl_cli`` module this process has loaded, each
    file as it was when the process started (for the package this process runs)."""
    found, prefix = {}, str(package)
    start = started_with()["files"] if package == PACKAGE_DIR else {}
    for module in list(sys.modules.values()):
        file = getattr(module, "__file__", None)
        # a cheap test first: resolving every loaded module's path (torch's thousands) took
        # a third of a second per checkpoint
        if not file or not file.endswith(".py"):
            continue
        if not (file.startswith(prefix) or getattr(module, "__name__", "").startswith("sarl_cli")):
            continue
        path = Path(file).resolve()
        if path.is_relative_to(package):
            name = path.relative_to(package).as_posix()
            found[name] = start[name][:16] if name in start else _digest(path)
    return dict(sorted(found.items()))


def code_record() -> dict[str, Any]:
    """What an artifact records of the code that made it: :func:`code_version` and the
    ``modules`` loaded by the time it is written."""
    return {**code_version(), "modules": module_digests()}


def changed_modules(recorded: dict[str, Any], package: Path = PACKAGE_DIR) -> list[str] | None:
    """The modules an artifact ran that differ in (or are gone from) the code under
    ``package``; None where it records no modules."""
    modules = recorded.get("modules")
    if not isinstance(modules, dict):
        return None
    return sorted(
        name for name, digest in modules.items()
        if not (package / name).is_file() or _digest(package / name) != digest
    )  # fmt: skip


def changed_since(commit: str, package: Path = PACKAGE_DIR) -> list[str] | None:
    """The ``.py`` files under ``package`` that differ between ``commit`` and the checkout
    (None without git or the commit)."""
    names = _git(package.parent, "diff", "--name-only", commit, "--", package.name)
    if names is None:
        return None
    prefix = f"{package.name}/"
    return [n.removeprefix(prefix) for n in names.splitlines() if n.endswith(".py")]


def equivalence(recorded: dict[str, Any] | None) -> tuple[str, str]:
    """How an artifact's code stands to the running code: ``("same", "")``; ``("equivalent",
    why)`` where every module it ran is unchanged; ``("other", what differs)``."""
    if same_code(recorded):
        return "same", ""
    if not recorded:
        return "other", "its code is not recorded"
    changed = changed_modules(recorded)
    if changed == []:
        return "equivalent", f"the {len(recorded['modules'])} modules it ran are unchanged"
    if changed is None and recorded.get("git_dirty"):
        return "other", "it records no modules, and its checkout had uncommitted changes"
    if changed is None and "git_commit" in recorded:
        changed = changed_since(recorded["git_commit"])
        if changed is None:
            return "other", "it records no modules, and git cannot compare its commit"
        if not changed:
            return "equivalent", "no module differs from the commit it was made at"
        return "other", "changed since its commit: " + shorten(changed)
    if changed is None:
        return "other", "it records neither its modules nor a commit"
    return "other", "changed among the modules it ran: " + shorten(changed)


def shorten(names: list[str], shown: int = 6) -> str:
    more = f" and {len(names) - shown} more" if len(names) > shown else ""
    return ", ".join(names[:shown]) + more


def same_code(recorded: dict[str, Any] | None, current: dict[str, Any] | None = None) -> bool:
    """Whether ``recorded`` (an artifact's ``code``; None if it records none) names the same
    sources as ``current`` (default: the running code)."""
    current = current or code_version()
    return bool(recorded) and recorded.get("sources_sha256") == current["sources_sha256"]


def describe_code(code: dict[str, Any] | None) -> str:
    """One line, e.g. ``sarl 0.1.0, git 1a2b3c4d5e6f (dirty), sources 9f8e7d6c5b4a``."""
    if not code:
        return "not recorded (made before sarl recorded its code)"
    parts = [f"sarl {code.get('sarl_version', '?')}"]
    if "git_commit" in code:
        dirty = " (dirty)" if code.get("git_dirty") else ""
        parts.append(f"git {code['git_commit'][:12]}{dirty}")
    sources = str(code.get("sources_sha256", "?")).removeprefix("sha256:")
    parts.append(f"sources {sources[:12]}")
    return ", ".join(parts)
