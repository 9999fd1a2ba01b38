"""``sarl info``: a dataset's or checkpoint's metadata, and whether this sarl's code made it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from sarl_cli.console import console, say


def info(
    path: Annotated[
        Path, typer.Argument(help="A dataset store (.zarr) or a checkpoint (.pt) of any stage.")
    ],
) -> None:
    """Print a dataset's or checkpoint's metadata after validating it, with the code that
    made it (sarl version, git commit and dirty flag, or a hash of the installed sources)."""
    from rich.table import Table

    from sarl_cli.provenance import code_version, describe_code, equivalence

    if path.is_file() or path.suffix == ".pt":  # a checkpoint; a dataset store is a folder
        from sarl_cli.checkpoint import load_checkpoint

        attrs = load_checkpoint(path, None)[0]
        if "history" in attrs:  # one record per epoch: the sidecar has them
            attrs["history"] = f"{len(attrs['history'])} epochs (in the .json sidecar)"
        attrs.pop("rng", None)  # a policy's resumable random state
    else:
        from sarl_cli.data import read_metadata

        attrs = read_metadata(path)
    if "code" in attrs or "sarl_version" in attrs:
        kind, why = equivalence(attrs.get("code"))
        whose = {
            "same": "this sarl's code",
            "equivalent": f"equivalent to this sarl's: {why}",
            "other": f"not this sarl's code: {why}",
        }[kind]
        attrs["code"] = f"{describe_code(attrs.get('code'))} ({whose})"
    attrs["code (this sarl)"] = describe_code(code_version())
    say(str(path))  # a line of its own: a title would wrap a long path
    table = Table(show_header=False)
    table.add_column("attribute", no_wrap=True)
    table.add_column("value", overflow="fold")  # a fingerprint is whole, or it is useless
    for key in sorted(attrs):
        value = attrs[key]
        table.add_row(key, json.dumps(value) if not isinstance(value, str) else value)
    console.print(table)
