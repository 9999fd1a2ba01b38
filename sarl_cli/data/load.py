"""Validate a dataset store and load it into RAM for the later stages.

Random minibatches are drawn from RAM, never from the store (zarr reads missing chunks back as
zeros, silently), so everything is read once here and checked against the fingerprint.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from sarl_cli.actions import ActionSpace
from sarl_cli.data.schema import (
    OLDEST_READABLE_VERSION,
    REQUIRED_ATTRS,
    SCHEMA_NAME,
    SCHEMA_VERSION,
    ContentHasher,
    attribute_problem,
    field_layout,
    upgrade,
)
from sarl_cli.errors import DatasetError


@dataclass(frozen=True)
class Dataset:
    """A dataset in RAM: one numpy array per schema field, plus the store's attributes."""

    path: Path
    meta: dict[str, Any]
    arrays: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.meta["n_transitions"])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    @property
    def action_space(self) -> ActionSpace:
        """The actions the ``action`` array holds: discrete indices or box vectors."""
        return ActionSpace.from_attr(self.meta["action_space"], self.meta["n_actions"])


def _open_group(path: Path) -> zarr.Group:
    if not path.exists():
        raise DatasetError(f"no dataset at {path} (create one with `sarl collect`)")
    try:
        node = zarr.open(str(path), mode="r")
    except Exception as exc:  # zarr raises several unrelated types for "not a store"
        raise DatasetError(f"{path} is not a readable zarr store: {exc}") from None
    if not isinstance(node, zarr.Group):
        raise DatasetError(f"{path} is a zarr array, not a sarl dataset group")
    return node


def read_metadata(path: str | Path) -> dict[str, Any]:
    """Return a store's attributes after checking schema, version and completeness."""
    path = Path(path)
    attrs = dict(_open_group(path).attrs)
    if attrs.get("schema") != SCHEMA_NAME:
        raise DatasetError(f"{path} is not a sarl dataset (schema {attrs.get('schema')!r})")
    version = attrs.get("schema_version")
    if not isinstance(version, int):
        raise DatasetError(f"{path} has no integer schema_version")
    if version > SCHEMA_VERSION:
        raise DatasetError(
            f"{path} uses dataset schema v{version}, newer than this sarl reads "
            f"(v{SCHEMA_VERSION}); upgrade sarl"
        )
    if version < OLDEST_READABLE_VERSION:
        raise DatasetError(f"{path} uses old dataset schema v{version}; collect it again")
    attrs = upgrade(attrs, version)
    if attrs.get("complete") is not True:
        raise DatasetError(f"{path} is incomplete (interrupted collect?); collect it again")
    missing = [key for key in REQUIRED_ATTRS if key not in attrs]
    if missing:
        raise DatasetError(f"{path} lacks required attributes: {', '.join(missing)}")
    problem = attribute_problem(attrs)
    if problem:
        raise DatasetError(f"{path} is corrupt: {problem}")
    return attrs


def _read_array(group: zarr.Group, path: Path, name: str) -> np.ndarray | None:
    """One array into RAM, None when absent; damaged array metadata is a one-line error."""
    try:
        if name not in group:
            return None
        return np.asarray(group[name][:])
    except Exception as exc:  # zarr raises JSON, value and key errors for damaged metadata
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DatasetError(f"{path} is corrupt: cannot read array {name!r} ({reason})") from None


def load_dataset(path: str | Path, verify: bool = True) -> Dataset:
    """Read a complete store into RAM; with ``verify``, recompute and check its fingerprint."""
    path = Path(path)
    meta = read_metadata(path)
    group = _open_group(path)
    space = ActionSpace.from_attr(meta["action_space"])
    layout = field_layout(tuple(meta["obs_shape"]), int(meta["state_dim"]), space)
    n = int(meta["n_transitions"])
    arrays: dict[str, np.ndarray] = {}
    hasher = ContentHasher(layout)
    for name, (dtype, shape) in layout.items():
        array = _read_array(group, path, name)
        if array is None:
            raise DatasetError(f"{path} is corrupt: array {name!r} is missing")
        if array.shape != (n, *shape) or array.dtype != np.dtype(dtype):
            raise DatasetError(
                f"{path} is corrupt: {name!r} is {array.dtype}{list(array.shape)}, "
                f"expected {dtype}{[n, *shape]}"
            )
        hasher.update(name, array)
        arrays[name] = array
    if verify and hasher.hexdigest(meta) != meta["fingerprint"]:
        raise DatasetError(
            f"{path} is corrupt: its arrays or attributes do not match its fingerprint"
        )
    actions = arrays["action"]
    if not space.contains(actions):
        if space.is_discrete:
            what = f"span {actions.min()}..{actions.max()}, not all among its"
        else:
            what = "are not all finite and within"
        raise DatasetError(f"{path} is corrupt: its actions {what} {space.describe()}")
    return Dataset(path, meta, arrays)
