"""The one rich console of sarl and its progress-bar helper.

Progress bars go to stderr and only when stderr is a terminal, so logs and pipes stay quiet.
"""

from __future__ import annotations

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

console = Console()
err_console = Console(stderr=True)


def progress_bar(*extra_columns: TextColumn) -> Progress:
    """A progress bar showing count, rate and ETA; hidden when stderr is not a terminal."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        *extra_columns,
        console=err_console,
        disable=not err_console.is_terminal,
        transient=False,
    )
