"""Expected failures, each turned by the CLI into one line on stderr and a non-zero exit.

Anything that is not a :class:`SarlError` is a bug and keeps its traceback.
"""

from __future__ import annotations


class SarlError(Exception):
    """Base class for failures a user can fix (bad input, missing files, wrong formats)."""

    exit_code = 1


class UsageError(SarlError):
    """An option value that cannot be used (unknown env, non-positive size, bad key=value)."""

    exit_code = 2


class DatasetError(SarlError):
    """A dataset store that is missing, incomplete, corrupt or of an unknown schema."""


class OutputExistsError(SarlError):
    """The output path already holds something and ``--force`` was not given."""


class WriteError(SarlError):
    """Writing an output failed (disk full, permission, missing or read-only filesystem)."""
