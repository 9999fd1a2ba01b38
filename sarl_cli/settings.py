"""Helpers for the hyperparameter dataclasses (``ReprConfig``, ``PolicyConfig``).

Each field carries its help text, so the CLI's ``--help`` and the checkpoints read the same
source; ``--set key=value`` goes through :func:`apply_settings`, which refuses unknown keys and
wrongly typed values with one clear line.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

from sarl_cli.errors import UsageError
from sarl_cli.validation import finite_float

T = TypeVar("T")
_TYPES = {"int": int, "float": float, "bool": bool, "str": str, "dict[str, Any]": dict}


class Settings:
    """Mixin of the hyperparameter dataclasses: checked copies and plain-dict export."""

    def replace(self: T, **changes: Any) -> T:
        """A copy with ``changes`` applied; unknown keys and wrongly typed values are refused."""
        return apply_settings(self, changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def check_finite(self) -> None:
        """Refuse NaN and infinite values in every float field (``--lr nan``, ``x=Infinity``)."""
        for f in dataclasses.fields(self):
            if f.type == "float":
                finite_float(f.name, getattr(self, f.name))


def setting(help_text: str, default: Any) -> Any:
    """A dataclass field with its help text."""
    return dataclasses.field(default=default, metadata={"help": help_text})


def setting_help(cls: type, name: str) -> str:
    return next(f.metadata["help"] for f in dataclasses.fields(cls) if f.name == name)


def apply_settings(config: T, changes: dict[str, Any]) -> T:
    """A copy of ``config`` with ``changes``; unknown keys and wrong types are usage errors."""
    fields = {f.name: f for f in dataclasses.fields(config)}
    unknown = sorted(set(changes) - set(fields))
    if unknown:
        raise UsageError(f"unknown setting {unknown[0]!r}; known: {', '.join(fields)}")
    typed = {name: _coerce(name, value, fields[name].type) for name, value in changes.items()}
    return dataclasses.replace(config, **typed)


def _coerce(name: str, value: Any, annotation: str) -> Any:
    kind = _TYPES[annotation]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise UsageError(f"setting {name} expects {annotation}, got {value!r}")
    return value
