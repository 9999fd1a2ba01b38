"""The dataset schema (``sarl.dataset``, version 3), documented in ``datasets/README.md``.

A store is a zarr v3 group with one array per field below (first axis: transition) and the
group attributes in :data:`REQUIRED_ATTRS`. The fingerprint covers the arrays and the
attributes in :data:`FINGERPRINTED_ATTRS`, the ones later stages rely on, so an edited
``n_actions`` fails verification like an edited array. Bump :data:`SCHEMA_VERSION` on any
change readers must know about (v2: attributes under the fingerprint; v3: the frames recipe
of third-party envs, :data:`OBS_ATTRS`, and optional ground truth).

v3's new attributes enter the fingerprint only where they differ from :data:`OBS_DEFAULTS`
(a sarl env used as it is), so a preset's v3 store has the fingerprint its v2 store had, and
v2 stores read as v3 stores with those defaults. Either way an edit changes the fingerprint.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sarl_cli.atomic import ArtifactKind

SCHEMA_NAME = "sarl.dataset"
SCHEMA_VERSION = 3
#: The oldest version this sarl reads (v2 stores are v3 stores of plain sarl envs).
OLDEST_READABLE_VERSION = 2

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
    "max_episode_steps",
    "n_envs",
    "n_episodes",
    "policy",
    "wrappers",
    "pixels",
    "obs_size",
    "state_source",
)

#: v3's frames recipe and ground-truth source, with the values of a sarl env used as it is.
OBS_DEFAULTS: dict[str, Any] = {
    "wrappers": [],
    "pixels": False,
    "obs_size": None,
    "state_source": "info",
}
OBS_ATTRS = tuple(OBS_DEFAULTS)

#: Attributes the fingerprint covers besides the arrays: what later stages read the store by.
FINGERPRINTED_ATTRS = (
    "env_id",
    "env_kwargs",
    "max_episode_steps",
    "seed",
    "n_envs",
    "policy",
    "n_transitions",
    "n_episodes",
    "n_actions",
    "obs_shape",
    "state_dim",
)


def _is_int(value: Any, minimum: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= minimum


#: attribute -> (check, what it must be); applied before any attribute is used.
ATTR_CHECKS = {
    "env_id": (lambda v: isinstance(v, str) and bool(v), "a non-empty string"),
    "env_kwargs": (lambda v: isinstance(v, dict), "an object"),
    "max_episode_steps": (
        lambda v: v is None or _is_int(v, 1),
        "an integer >= 1, or null (the env's own episode ends)",
    ),
    "seed": (lambda v: _is_int(v, 0), "an integer >= 0"),
    "n_envs": (lambda v: _is_int(v, 1), "an integer >= 1"),
    "policy": (lambda v: isinstance(v, str), "a string"),
    "n_transitions": (lambda v: _is_int(v, 1), "an integer >= 1"),
    "n_episodes": (lambda v: _is_int(v, 1), "an integer >= 1"),
    "n_actions": (lambda v: _is_int(v, 2), "an integer >= 2"),
    "obs_shape": (
        lambda v: isinstance(v, list) and len(v) == 3 and all(_is_int(d, 1) for d in v),
        "a list of three positive integers (H, W, C)",
    ),
    "state_dim": (lambda v: _is_int(v, 0), "an integer >= 0"),
    "wrappers": (
        lambda v: (
            isinstance(v, list)
            and all(
                isinstance(w, dict)
                and set(w) == {"class", "kwargs"}
                and isinstance(w["class"], str)
                and ":" in w["class"]
                and isinstance(w["kwargs"], dict)
                for w in v
            )
        ),
        'a list of {"class": "module:Class", "kwargs": {...}}',
    ),
    "pixels": (lambda v: isinstance(v, bool), "true or false"),
    "obs_size": (
        lambda v: (
            v is None or (isinstance(v, list) and len(v) == 2 and all(_is_int(d, 1) for d in v))
        ),
        "null or a list of two positive integers (H, W)",
    ),
    "state_source": (
        lambda v: v in ("info", "observation", "none"),
        '"info", "observation" or "none"',
    ),
    "fingerprint": (lambda v: isinstance(v, str) and v.startswith("sha256:"), "a sha256: digest"),
}


def attribute_problem(attrs: Mapping[str, Any]) -> str | None:
    """The first attribute of :data:`ATTR_CHECKS` that is out of its domain, described."""
    for name, (ok, expected) in ATTR_CHECKS.items():
        if not ok(attrs[name]):
            return f"attribute {name!r} is {attrs[name]!r}, expected {expected}"
    return None


def is_dataset_store(path: Path) -> bool:
    """True for a zarr group whose attributes carry the ``sarl.dataset`` schema marker."""
    try:
        meta = json.loads((Path(path) / "zarr.json").read_text())
    except (OSError, ValueError):
        return False
    if not isinstance(meta, dict) or meta.get("node_type") != "group":
        return False
    attrs = meta.get("attributes")
    return isinstance(attrs, dict) and attrs.get("schema") == SCHEMA_NAME


#: What ``sarl collect --force`` may replace.
DATASET_STORE = ArtifactKind("a sarl dataset store", True, is_dataset_store)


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

    def hexdigest(self, attrs: Mapping[str, Any]) -> str:
        """The fingerprint of the arrays fed so far and of ``attrs``' fingerprinted entries."""
        summary: dict[str, Any] = {
            name: [dtype, list(shape), self._rows[name], self._hashes[name].hexdigest()]
            for name, (dtype, shape) in self._layout.items()
        }
        summary["attributes"] = {name: attrs[name] for name in FINGERPRINTED_ATTRS}
        summary["attributes"] |= {
            name: attrs[name] for name in OBS_ATTRS if attrs[name] != OBS_DEFAULTS[name]
        }
        return "sha256:" + hashlib.sha256(json.dumps(summary, sort_keys=True).encode()).hexdigest()
