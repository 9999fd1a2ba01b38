"""Atomic outputs: build under a hidden temporary name beside the target, then rename.

A crash or Ctrl-C mid-write leaves at most a hidden ``.NAME.tmp-*`` entry, never a half-written
artifact under the real name, and an existing output is only replaced (with ``force``) once the
new one is complete.
"""

from __future__ import annotations

import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sarl_cli.errors import OutputExistsError, SarlError


def check_writable(target: Path, force: bool) -> None:
    """Fail early, before any work, if ``target`` exists (without force) or cannot be written."""
    if target.exists() and not force:
        raise OutputExistsError(f"{target} already exists; pass --force to replace it")
    ensure_writable_folder(target.parent)


def ensure_writable_folder(folder: Path) -> None:
    """Create ``folder`` (and its parents) if needed; fail in one line if it cannot be written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SarlError(f"cannot create output folder {folder}: {exc.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise SarlError(f"cannot write to {folder}: permission denied")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    elif path.exists() or path.is_symlink():
        path.unlink(missing_ok=True)


@contextmanager
def atomic_output(target: Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path to build ``target`` at (file or folder); publish it on success.

    On any exception the temporary path is removed and an existing ``target`` is untouched.
    """
    target = Path(target)
    check_writable(target, force)
    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    tmp = target.with_name(f".{target.name}.tmp-{token}")
    try:
        yield tmp
        if target.exists() or target.is_symlink():
            if not force:  # appeared while we were working
                raise OutputExistsError(f"{target} already exists; pass --force to replace it")
            old = target.with_name(f".{target.name}.old-{token}")
            os.replace(target, old)
            try:
                os.replace(tmp, target)
            except BaseException:
                os.replace(old, target)  # put the previous output back
                raise
            _remove(old)
        else:
            os.replace(tmp, target)
    except BaseException:
        _remove(tmp)
        raise


def write_bytes_atomic(target: Path, data: bytes, force: bool = False) -> None:
    """Write ``data`` to ``target`` atomically (used for checkpoints and JSON sidecars)."""
    with atomic_output(target, force) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
