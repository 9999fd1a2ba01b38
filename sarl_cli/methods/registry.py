"""Name -> representation method class. A method registers itself with ``@register``.

Its name must also be in :data:`sarl_cli.repr_config.METHOD_NAMES`, the torch-free list the
CLI validates ``--method`` against before importing anything heavy.
"""

from __future__ import annotations

from sarl_cli.errors import UsageError
from sarl_cli.repr_config import METHOD_NAMES

METHODS: dict[str, type] = {}


def register(cls: type) -> type:
    if cls.name in METHODS:
        raise ValueError(f"method {cls.name!r} registered twice")
    if cls.name not in METHOD_NAMES:
        raise ValueError(f"method {cls.name!r} is missing from repr.config.METHOD_NAMES")
    METHODS[cls.name] = cls
    return cls


def get_method(name: str) -> type:
    """The class registered as ``name``; a clear error listing the known ones otherwise."""
    try:
        return METHODS[name]
    except KeyError:
        raise UsageError(f"unknown method {name!r}; known: {', '.join(METHODS)}") from None
