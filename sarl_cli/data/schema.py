"""The dataset schema (``sarl.dataset``, version 5), documented in ``datasets/README.md``.

A store is a zarr v3 group with one array per field below (first axis: transition) and the
group attributes in :data:`REQUIRED_ATTRS`. The fingerprint covers the arrays and the
attributes in :data:`FINGERPRINTED_ATTRS`, the ones later stages rely on, so an edited
``n_actions`` fails verification like an edited array. Bump :data:`SCHEMA_VERSION` on any
change readers must know about (v2: attributes under the fingerprint; v3: the frames recipe
of third-party envs, :data:`OBS_ATTRS`, and optional ground truth; v4: box actions, the
``action_space`` attribute, and ``frame_stack``; v5: ``action_repeat``).

Attributes added since v2 enter the fingerprint only where they differ from a sarl env used
as it is (:data:`OBS_DEFAULTS`; ``action_space`` only for a box), so a preset's v4 store has
the fingerprint its v2 store had, and older stores read as v4 stores with those defaults
(:func:`upgrade`). Either way an edit changes the fingerprint.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sarl_cli.actions import ActionSpace
from sarl_cli.atomic import ArtifactKind
from sarl_cli.errors import UsageError

SCHEMA_NAME = "sarl.dataset"
SCHEMA_VERSION = 5
#: The oldest version this sarl reads (v2 and v3 stores are v4 stores of discrete actions).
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
    "action_space",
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
    "frame_stack",
    "action_repeat",
)

#: The frames recipe (v3; ``frame_stack`` v4) and ground-truth source, with the values of a
#: sarl env used as it is.
OBS_DEFAULTS: dict[str, Any] = {
    "wrappers": [],
    "pixels": False,
    "obs_size": None,
    "state_source": "info",
    "frame_stack": 1,
    "action_repeat": 1,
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


def _action_space(attr: Any) -> ActionSpace | None:
    """The :class:`ActionSpace` an ``action_space`` attribute describes, None if it is not one."""
    if not isinstance(attr, dict):
        return None
    try:
        return ActionSpace.from_attr(attr)
    except (UsageError, KeyError, TypeError, ValueError):
        return None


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
    "n_actions": (lambda v: v == 0 or _is_int(v, 2), "an integer >= 2 (0 for box actions)"),
    "action_space": (
        lambda v: _action_space(v) is not None,
        '{"type": "discrete", "n": K} or {"type": "box", "low": [...], "high": [...]}',
    ),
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
    "frame_stack": (lambda v: _is_int(v, 1), "an integer >= 1"),
    "action_repeat": (lambda v: _is_int(v, 1), "an integer >= 1"),
    "fingerprint": (lambda v: isinstance(v, str) and v.startswith("sha256:"), "a sha256: digest"),
}


def attribute_problem(attrs: Mapping[str, Any]) -> str | None:
    """The first attribute of :data:`ATTR_CHECKS` that is out of its domain, described, or an
    ``n_actions`` that is not the action space's (K, or 0 for a box)."""
    for name, (ok, expected) in ATTR_CHECKS.items():
        if not ok(attrs[name]):
            return f"attribute {name!r} is {attrs[name]!r}, expected {expected}"
    space = _action_space(attrs["action_space"])
    if attrs["n_actions"] != space.n:
        return (
            f"attribute 'n_actions' is {attrs['n_actions']}, but 'action_space' is "
            f"{space.describe()} (n_actions {space.n})"
        )
    return None


def upgrade(attrs: Mapping[str, Any], version: int) -> dict[str, Any]:
    """The attributes of a v2 or v3 store as v4 reads them: a sarl env used as it is (v2), one
    frame per observation, and the discrete actions ``0..n_actions-1`` (both before v4)."""
    attrs = dict(attrs)
    if version == 2:
        attrs = {**copy.deepcopy(OBS_DEFAULTS), **attrs}
    if version < 5:
        attrs.setdefault("action_repeat", 1)
    if version < 4:
        attrs.setdefault("frame_stack", 1)
        attrs.setdefault("action_space", {"type": "discrete", "n": attrs.get("n_actions")})
    return attrs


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


def field_layout(
    obs_shape: tuple[int, ...], state_dim: int, action_space: ActionSpace | None = None
) -> dict[str, tuple[str, tuple]]:
    """Field name -> (dtype, per-transition shape), in the order the fingerprint hashes them.

    ``action`` is an int64 index of a discrete action (``action_space`` None: discrete, as
    every K has the same layout), or a float32 vector of a box's size.
    """
    space = ActionSpace.discrete(2) if action_space is None else action_space  # any K alike
    return {
        "obs": ("uint8", tuple(obs_shape)),
        "action": (space.dtype.name, space.shape),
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
        if attrs["action_space"]["type"] != "discrete":  # discrete: n_actions says it all
            summary["attributes"]["action_space"] = attrs["action_space"]
        return "sha256:" + hashlib.sha256(json.dumps(summary, sort_keys=True).encode()).hexdigest()
