"""The dataset schema (``sarl.dataset``, version 1), documented in ``datasets/README.md``.

A store is a zarr v3 group with one array per field below (first axis: transition) and the
group attributes in :data:`REQUIRED_ATTRS`. Bump :data:`SCHEMA_VERSION` on any change readers
must know about.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping

import numpy as np

SCHEMA_NAME = "sarl.dataset"
SCHEMA_VERSION = 1

REQUIRED_ATTRS = (
    "schema",
    "schema_version",
    "complete",
    "env_id",
    "env_kwargs",
    "seed",
    "n_transitions",
    "n_actions",
    "obs_shape",
    "state_dim",
    "sarl_version",
    "created",
    "fingerprint",
)


def field_layout(obs_shape: tuple[int, ...], state_dim: int) -> dict[str, tuple[str, tuple]]:
    """Field name -> (dtype, per-transition shape), in the order the fingerprint hashes them."""
    return {
        "obs": ("uint8", tuple(obs_shape)),
        "action": ("int64", ()),
        "reward": ("float32", ()),
        "next_obs": ("uint8", tuple(obs_shape)),
        "terminated": ("bool", ()),
        "truncated": ("bool", ()),
        "episode": ("int64", ()),
        "state": ("float32", (state_dim,)),
        "next_state": ("float32", (state_dim,)),
    }


class ContentHasher:
    """SHA-256 fingerprint of a dataset's arrays, fed in row order, independent of chunking.

    Each field is hashed on its own (so chunks of different fields can arrive interleaved) and
    the final fingerprint hashes the per-field digests with their dtypes and shapes.
    """

    def __init__(self, layout: Mapping[str, tuple[str, tuple]]) -> None:
        self._layout = dict(layout)
        self._hashes = {name: hashlib.sha256() for name in layout}
        self._rows = dict.fromkeys(layout, 0)

    def update(self, name: str, rows: np.ndarray) -> None:
        self._hashes[name].update(np.ascontiguousarray(rows).data)
        self._rows[name] += len(rows)

    def hexdigest(self) -> str:
        summary = {
            name: [dtype, list(shape), self._rows[name], self._hashes[name].hexdigest()]
            for name, (dtype, shape) in self._layout.items()
        }
        return "sha256:" + hashlib.sha256(json.dumps(summary, sort_keys=True).encode()).hexdigest()
