"""Checkpoints: one ``.pt`` file per stage output plus a JSON sidecar with the same metadata.

The file holds tensors and JSON-compatible metadata only, so it loads with
``torch.load(..., weights_only=True)`` (no pickled code). Loading refuses other formats, newer
format versions and the wrong kind with one clear message. Writes are atomic.
"""

from __future__ import annotations

import datetime as dt
import io
import json
import pickle
from pathlib import Path
from typing import Any

import torch

from sarl_cli.atomic import check_writable, write_bytes_atomic
from sarl_cli.errors import SarlError

FORMAT_NAME = "sarl.checkpoint"
FORMAT_VERSION = 1
KINDS = ("representation", "policy")


class CheckpointError(SarlError):
    """A checkpoint that is missing, unreadable, of another format or of the wrong kind."""


def sidecar_path(path: Path) -> Path:
    return path.with_suffix(path.suffix + ".json")


def save_checkpoint(
    path: Path, kind: str, state_dict: dict[str, torch.Tensor], metadata: dict, force: bool
) -> dict[str, Any]:
    """Write ``path`` and its ``.json`` sidecar; returns the full metadata written."""
    from sarl_cli import __version__

    if kind not in KINDS:
        raise ValueError(f"unknown checkpoint kind {kind!r}")
    path = Path(path)
    check_writable(path, force)
    check_writable(sidecar_path(path), force)
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "sarl_version": __version__,
        "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        **metadata,
    }
    json_text = json.dumps(meta, indent=2, sort_keys=True)
    meta = json.loads(json_text)  # plain JSON types only, so weights_only loading accepts them
    buffer = io.BytesIO()
    tensors = {name: t.detach().cpu().contiguous() for name, t in state_dict.items()}
    torch.save({"metadata": meta, "state_dict": tensors}, buffer)
    # The tensors first, then the sidecar that describes them (plots read the sidecar).
    write_bytes_atomic(path, buffer.getvalue(), force)
    write_bytes_atomic(sidecar_path(path), json_text.encode() + b"\n", force=True)
    return meta


def load_checkpoint(path: str | Path, kind: str) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """Read a checkpoint of ``kind``; returns ``(metadata, state_dict)``."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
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
    if meta.get("kind") != kind:
        raise CheckpointError(f"{path} is a {meta.get('kind')} checkpoint, not a {kind} one")
    return meta, payload["state_dict"]


def newest_checkpoint(folder: Path, pattern: str = "*.pt") -> Path:
    """The most recently written checkpoint in ``folder`` matching ``pattern``."""
    found = sorted(Path(folder).glob(pattern), key=lambda p: p.stat().st_mtime)
    if not found:
        raise CheckpointError(f"no checkpoint matching {pattern} in {folder}")
    return found[-1]
