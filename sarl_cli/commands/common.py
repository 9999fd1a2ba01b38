"""What every command shares: one line per expected error, and ``key=value`` options."""

from __future__ import annotations

import functools
import json
import re
from typing import Annotated, Any

import typer

from sarl_cli.console import say
from sarl_cli.errors import SarlError, UsageError

#: ``--device`` of every command that runs torch.
DeviceOption = Annotated[str, typer.Option(help="auto (cuda if available), cpu or cuda.")]

#: What Ctrl-C leaves behind, per command (others write atomically, so nothing).
INTERRUPTED = {
    "fit_policy": "finished checkpoints are kept; rerun with --resume to continue",
    "fit_repr": "a trained method keeps its finished epochs in <out>.partial; "
    "rerun with --resume to continue",
}


def reports_errors(command):
    """Turn SarlError into one line, ``error:`` in red, and its exit code; Ctrl-C into exit 130."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except SarlError as exc:
            say(("error:", "bold red"), f" {exc}", err=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            left = INTERRUPTED.get(command.__name__, "nothing was written")
            say(("interrupted", "bold red"), f"; {left}", err=True)
            raise typer.Exit(130) from None

    return wrapper


def parse_key_values(pairs: list[str] | None, option: str) -> dict[str, Any]:
    """``["size=6", "goal=[2,3]"]`` -> ``{"size": 6, "goal": [2, 3]}``; values are JSON or text."""
    parsed: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, raw = pair.partition("=")
        if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise UsageError(f"{option} expects key=value, got {pair!r}")
        try:
            parsed[key] = json.loads(raw)
        except json.JSONDecodeError:
            parsed[key] = raw
    return parsed
