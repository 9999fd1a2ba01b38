"""Atomic outputs, and what ``--force`` may replace.

Outputs are built under a hidden temporary name beside the target, then renamed into place, so
a crash or Ctrl-C mid-write leaves at most a hidden ``.NAME.tmp-*`` entry, never a half-written
artifact under the real name. A file replaces its predecessor in one ``rename``; a folder moves
its predecessor aside first and deletes it only once the new one is in place.

``--force`` replaces only what the command itself would write: the existing path must be of the
:class:`ArtifactKind` the command writes, recognised by that kind's schema marker (never by its
name), and must not be one of the command's inputs. Every ``OSError`` on the way (disk full,
permission, missing parent, read-only or pseudo filesystem) becomes one :class:`WriteError`
line, and the temporaries are removed.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from sarl_cli.errors import OutputExistsError, UsageError, WriteError


@dataclass(frozen=True)
class ArtifactKind:
    """What a command writes at a path, and how to recognise one already there.

    Attributes:
        description: what it is, for messages ("a sarl dataset store").
        is_directory: a folder (zarr store, seed folder) rather than a file.
        recognises: True when an existing path carries this kind's schema marker.
    """

    description: str
    is_directory: bool
    recognises: Callable[[Path], bool]


#: Files sarl rewrites inside folders it has already recognised as its own (policy logs).
OWN_FILE = ArtifactKind("a file", False, Path.is_file)


def json_marked(path: Path, key: str, value: str) -> bool:
    """True for a JSON object file whose ``key`` is ``value`` (a schema marker)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.get(key) == value


def describe_os_error(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def check_writable(
    target: Path, force: bool, kind: ArtifactKind, inputs: Iterable[Path] = ()
) -> None:
    """Fail early, before any work, if ``target`` cannot be written or must not be replaced.

    Refused: a name that is a folder reference (``.``, ``..``), a path that is or contains or
    lies inside one of ``inputs``, an existing path without ``force``, and with ``force`` an
    existing path that is not of ``kind``. The parent folder is created and test-written.
    """
    target = Path(target)
    if target.name in ("", ".", "..") or target.resolve() == Path.cwd().resolve():
        raise UsageError(f"{target} names a folder, not a path for {kind.description}")
    check_not_input(target, inputs)
    if target.exists() or target.is_symlink():
        if not force:
            raise OutputExistsError(f"{target} already exists; pass --force to replace it")
        check_replaceable(target, kind)
    ensure_writable_folder(target.parent)


def check_not_input(target: Path, inputs: Iterable[Path]) -> None:
    """Refuse an output that is one of the command's inputs, holds one, or lies inside one."""
    out = Path(target).resolve()
    for given in inputs:
        source = Path(given).resolve()
        if out == source or source in out.parents or out in source.parents:
            raise UsageError(
                f"{target} is this command's input {given} (or holds it, or lies inside it); "
                "write the output somewhere else"
            )


def check_replaceable(target: Path, kind: ArtifactKind) -> None:
    """With ``--force``: refuse to replace anything that is not of ``kind``."""
    if target.is_symlink():
        raise OutputExistsError(f"{target} is a symbolic link; --force does not replace links")
    if target.is_dir() != kind.is_directory or not kind.recognises(target):
        what = "folder" if target.is_dir() else "file"
        raise OutputExistsError(
            f"{target} is a {what} that is not {kind.description}; --force only replaces "
            "what this command writes, so remove it yourself if you mean to"
        )


def ensure_writable_folder(folder: Path) -> None:
    """Create ``folder`` (and its parents) if needed and test-write a file in it.

    ``os.access`` says yes on read-only mounts and pseudo filesystems (``/proc``, ``/sys``), so
    the test writes, syncs and removes a real file.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(
            f"cannot create output folder {folder}: {describe_os_error(exc)}"
        ) from None
    probe = folder / f".sarl-write-test-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        with open(probe, "wb") as fh:
            fh.write(b"sarl")
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise WriteError(f"cannot write to {folder}: {describe_os_error(exc)}") from None
    finally:
        _remove(probe)


def _remove(path: Path) -> None:
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    except OSError:
        pass  # best effort: a leftover hidden temporary is harmless


def _hidden_sibling(target: Path, tag: str) -> Path:
    return target.with_name(f".{target.name}.{tag}-{os.getpid()}-{secrets.token_hex(4)}")


def _sync_folder(folder: Path) -> None:
    """Make a rename durable (best effort: not every filesystem can sync a folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def move_aside(path: Path) -> Path:
    """Rename ``path`` to a hidden sibling (to be deleted, or restored, later)."""
    aside = _hidden_sibling(path, "old")
    try:
        os.replace(path, aside)
    except OSError as exc:
        raise WriteError(f"cannot move {path} aside: {describe_os_error(exc)}") from None
    return aside


def restore(aside: Path, path: Path) -> None:
    """Put a folder moved aside by :func:`move_aside` back, dropping whatever replaced it."""
    _remove(path)
    os.replace(aside, path)


def discard(aside: Path) -> None:
    """Delete what :func:`move_aside` set aside, once its replacement is in place."""
    _remove(aside)


def _publish(tmp: Path, target: Path, force: bool, kind: ArtifactKind) -> None:
    if target.exists() or target.is_symlink():
        if not force:  # appeared while we were working
            raise OutputExistsError(f"{target} already exists; pass --force to replace it")
        check_replaceable(target, kind)
        if kind.is_directory:  # rename cannot replace a non-empty folder in one step
            old = move_aside(target)
            try:
                os.replace(tmp, target)
            except BaseException:
                os.replace(old, target)  # put the previous output back
                raise
            _sync_folder(target.parent)
            _remove(old)
            return
    os.replace(tmp, target)  # atomic, also over an existing file
    _sync_folder(target.parent)


@contextmanager
def atomic_output(
    target: Path, force: bool, kind: ArtifactKind, inputs: Iterable[Path] = ()
) -> Iterator[Path]:
    """Yield a temporary path to build ``target`` at (file or folder); publish it on success.

    On any exception the temporary path is removed and an existing ``target`` is untouched; an
    ``OSError`` (disk full, permission...) becomes one :class:`WriteError` line.
    """
    target = Path(target)
    check_writable(target, force, kind, inputs)
    tmp = _hidden_sibling(target, "tmp")
    try:
        yield tmp
        _publish(tmp, target, force, kind)
    except OSError as exc:
        _remove(tmp)
        raise WriteError(f"cannot write {target}: {describe_os_error(exc)}") from None
    except BaseException:
        _remove(tmp)
        raise


def write_durably(path: Path, data: bytes) -> None:
    """Write ``data`` to a new file and sync it to disk (before it is renamed into place)."""
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def write_bytes_atomic(target: Path, data: bytes, force: bool, kind: ArtifactKind) -> None:
    """Write ``data`` to ``target`` atomically and durably (sidecars, logs, copied files)."""
    with atomic_output(target, force, kind) as tmp:
        write_durably(tmp, data)
