"""Checkpoints: one ``.pt`` file per stage output plus a JSON sidecar with the same metadata.

The file holds tensors and JSON-compatible metadata only, so it loads with
``torch.load(..., weights_only=True)`` (no pickled code). Loading refuses other formats, newer
format versions, the wrong kind and metadata that lacks what a later stage reads (see
:data:`REQUIRED_METADATA`) or records an unreadable action space, each with one clear line.
Checkpoints from before continuous actions record no ``action_space``: they read as the
discrete space of their ``n_actions`` (:func:`action_space_of`). Writes are atomic, and ``--force``
replaces only a file that is itself a sarl checkpoint of the same kind.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import io
import json
import pickle
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.atomic import (
    ArtifactKind,
    atomic_output,
    check_writable,
    json_marked,
    write_durably,
)
from sarl_cli.errors import SarlError
from sarl_cli.provenance import code_record
from sarl_cli.version import __version__

FORMAT_NAME = "sarl.checkpoint"
FORMAT_VERSION = 1
KINDS = ("representation", "policy")

#: Metadata each kind must carry, as dotted key -> type; later stages read these without
#: further checks, so a checkpoint lacking one is refused on load.
REQUIRED_METADATA: dict[str, dict[str, type | tuple[type, ...]]] = {
    "representation": {
        "method": str,
        "config": dict,
        "env_id": str,
        "env_kwargs": dict,
        "obs_shape": list,
        "n_actions": int,
        "latent_dim": int,
        "inputs.dataset.path": str,
        "inputs.dataset.fingerprint": str,
        "metrics": dict,
    },
    "policy": {
        "algo": str,
        "config": dict,
        "config.steps": int,
        "env_id": str,
        "env_kwargs": dict,
        "seed": int,
        "n_actions": int,
        "latent_dim": int,
        "inputs.representation.path": str,
        "inputs.representation.sha256": str,
        "inputs.representation.method": str,
        "progress.env_step": int,
        "progress.episodes": int,
        "progress.episode_lines": int,
        "progress.eval_lines": int,
        "progress.complete": bool,
        "rng": dict,
    },
}


class CheckpointError(SarlError):
    """A checkpoint that is missing, unreadable, of another format or of the wrong kind."""


def sidecar_path(path: Path) -> Path:
    return path.with_suffix(path.suffix + ".json")


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes: how a policy names the representation it was trained on."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def with_prefix(prefix: str, state: dict[str, Any]) -> dict[str, Any]:
    """``{"w": t}`` -> ``{"prefix.w": t}``: several parts' states in one flat checkpoint map."""
    return {f"{prefix}.{key}": value for key, value in state.items()}


def under_prefix(prefix: str, state: dict[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`with_prefix`: the entries under ``prefix.``, without it."""
    start = f"{prefix}."
    return {key[len(start) :]: value for key, value in state.items() if key.startswith(start)}


def load_marked(path: Path, format_name: str) -> dict[str, Any] | None:
    """The payload of a torch file whose metadata names ``format_name`` as its format, None
    for anything else (memory-mapped, so telling sarl's files from others reads no weights)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            payload = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception:
        return None
    meta = payload.get("metadata") if isinstance(payload, dict) else None
    return payload if isinstance(meta, dict) and meta.get("format") == format_name else None


def _reads_as_checkpoint(path: Path, kind: str) -> bool:
    payload = load_marked(path, FORMAT_NAME)
    return payload is not None and payload["metadata"].get("kind") == kind


def checkpoint_kind(kind: str) -> ArtifactKind:
    """The artifact ``--force`` may replace where a ``kind`` checkpoint goes."""
    return ArtifactKind(
        f"a sarl {kind} checkpoint", False, lambda path: _reads_as_checkpoint(path, kind)
    )


SIDECAR = ArtifactKind(
    "a sarl checkpoint's JSON sidecar", False, lambda path: json_marked(path, "format", FORMAT_NAME)
)


def check_checkpoint_writable(
    path: Path, kind: str, force: bool, inputs: Iterable[Path] = ()
) -> None:
    """Fail before any work if the checkpoint or its sidecar cannot be written at ``path``."""
    check_writable(path, force, checkpoint_kind(kind), inputs)
    check_writable(sidecar_path(path), force, SIDECAR, inputs)


def save_checkpoint(
    path: Path,
    kind: str,
    state_dict: dict[str, torch.Tensor],
    metadata: dict,
    force: bool,
    inputs: Iterable[Path] = (),
) -> dict[str, Any]:
    """Write ``path`` and its ``.json`` sidecar; returns the full metadata written.

    ``inputs`` are the paths the checkpoint was made from, which it must never replace.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown checkpoint kind {kind!r}")
    path = Path(path)
    inputs = list(inputs)
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "sarl_version": __version__,
        "code": code_record(),  # the code that made it (a caller's own "code" wins)
        "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        **metadata,
    }
    json_text = json.dumps(meta, indent=2, sort_keys=True)
    meta = json.loads(json_text)  # plain JSON types only, so weights_only loading accepts them
    buffer = io.BytesIO()
    tensors = {name: t.detach().cpu().contiguous() for name, t in state_dict.items()}
    torch.save({"metadata": meta, "state_dict": tensors}, buffer)
    # Both files are written in full before either is renamed into place, so a failed write
    # (a full disk) publishes neither; the tensors are published first, then their sidecar.
    with atomic_output(sidecar_path(path), force, SIDECAR, inputs) as json_tmp:
        with atomic_output(path, force, checkpoint_kind(kind), inputs) as tmp:
            write_durably(tmp, buffer.getvalue())
            write_durably(json_tmp, json_text.encode() + b"\n")
    return meta


def _lookup(meta: dict, dotted: str) -> Any:
    value: Any = meta
    for key in dotted.split("."):
        if not isinstance(value, dict) or key not in value:
            raise KeyError(dotted)
        value = value[key]
    return value


def check_metadata(path: Path, meta: dict[str, Any], kind: str) -> None:
    """Refuse metadata that lacks a key of :data:`REQUIRED_METADATA` or holds the wrong type."""
    for dotted, expected in REQUIRED_METADATA[kind].items():
        try:
            value = _lookup(meta, dotted)
        except KeyError:
            raise CheckpointError(f"{path} is corrupt: its metadata lacks {dotted!r}") from None
        wrong_bool = isinstance(value, bool) and expected is int
        if wrong_bool or not isinstance(value, expected):
            raise CheckpointError(
                f"{path} is corrupt: metadata {dotted!r} is {type(value).__name__}, "
                f"expected {getattr(expected, '__name__', expected)}"
            )


def action_space_of(meta: dict[str, Any]) -> ActionSpace:
    """The env actions a checkpoint records: its ``action_space`` (written since continuous
    actions), else the discrete space of its ``n_actions`` (every checkpoint before)."""
    return ActionSpace.from_attr(meta.get("action_space"), meta["n_actions"])


def check_action_space(path: Path, meta: dict[str, Any]) -> None:
    """Refuse a recorded ``action_space`` that does not read back, or that disagrees with the
    ``n_actions`` beside it (K for discrete actions, 0 for a box)."""
    try:
        space = action_space_of(meta)
    except (SarlError, KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(
            f"{path} is corrupt: its action_space does not read ({exc})"
        ) from None
    if space.n != meta["n_actions"]:
        raise CheckpointError(
            f"{path} is corrupt: its action_space ({space.describe()}) disagrees with its "
            f"n_actions {meta['n_actions']}"
        )


def load_sidecar(path: str | Path, kind: str) -> dict[str, Any]:
    """A checkpoint's metadata from its JSON sidecar alone, checked like the checkpoint's:
    for readers that want only the metadata (curves, run status, records), which read it
    without the tensors, and where only the sidecar is kept (a records folder)."""
    sidecar = sidecar_path(Path(path))
    try:
        meta = json.loads(sidecar.read_text())
    except OSError:
        raise CheckpointError(f"no checkpoint sidecar at {sidecar}") from None
    except ValueError:
        raise CheckpointError(f"{sidecar} is not JSON") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise CheckpointError(f"{sidecar} is not a sarl checkpoint's sidecar")
    if meta.get("kind") != kind:
        raise CheckpointError(f"{sidecar} is a {meta.get('kind')} checkpoint's, not a {kind}'s")
    check_metadata(sidecar, meta, kind)
    return meta


def load_checkpoint(
    path: str | Path, kind: str | None
) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """Read a checkpoint of ``kind`` (None: of either kind); returns ``(metadata, state_dict)``."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        with warnings.catch_warnings():  # torch warns before refusing a code-running pickle
            warnings.simplefilter("ignore")
            # mmap: readers that want only the metadata (plot curves reads every seed's
            # checkpoint, replay buffer included) touch just the pages they use
            payload = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except pickle.UnpicklingError:
        raise CheckpointError(
            f"{path} is not a readable sarl checkpoint (not a weights-only torch file)"
        ) from None
    except Exception as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(f"{path} is not a readable sarl checkpoint ({reason})") from None
    meta = payload.get("metadata") if isinstance(payload, dict) else None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise CheckpointError(f"{path} is not a sarl checkpoint")
    version = meta.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint format v{version}, newer than this sarl reads "
            f"(v{FORMAT_VERSION}); upgrade sarl"
        )
    if kind is None and meta.get("kind") in KINDS:
        kind = meta["kind"]
    if meta.get("kind") != kind:
        wanted = kind or " or ".join(KINDS)
        raise CheckpointError(f"{path} is a {meta.get('kind')} checkpoint, not a {wanted} one")
    check_metadata(path, meta, kind)
    check_action_space(path, meta)
    state_dict = payload.get("state_dict")
    if not isinstance(state_dict, dict):
        raise CheckpointError(f"{path} is corrupt: it holds no state_dict")
    return meta, state_dict


def newest_checkpoint(folder: Path, pattern: str = "*.pt") -> Path:
    """The most recently written checkpoint in ``folder`` matching ``pattern``."""
    found = sorted(Path(folder).glob(pattern), key=lambda p: p.stat().st_mtime)
    if not found:
        raise CheckpointError(f"no checkpoint matching {pattern} in {folder}")
    return found[-1]
