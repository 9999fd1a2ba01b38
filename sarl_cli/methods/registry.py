"""Name -> representation method class. A method registers itself with ``@register``."""

from __future__ import annotations

from sarl_cli.errors import UsageError

METHODS: dict[str, type] = {}


def register(cls: type) -> type:
    if cls.name in METHODS:
        raise ValueError(f"method {cls.name!r} registered twice")
    METHODS[cls.name] = cls
    return cls


def get_method(name: str) -> type:
    """The class registered as ``name``; a clear error listing the known ones otherwise."""
    try:
        return METHODS[name]
    except KeyError:
        raise UsageError(f"unknown method {name!r}; known: {', '.join(METHODS)}") from None
