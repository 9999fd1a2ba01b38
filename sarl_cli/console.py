"""The one rich console of sarl and its progress-bar helpers.

Progress bars go to stderr and only when stderr is a terminal, so logs and pipes stay quiet.
Stages report progress through two callbacks, ``on_start(description, total)`` and
``on_progress(count)``, which :func:`progress_callbacks` turns into a bar; stage code never
touches rich.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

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


#: ``on_start(description, total)`` and ``on_progress(count)``, as stage functions take them.
StartCallback = Callable[[str, int], None]
ProgressCallback = Callable[[int], None]


@contextmanager
def progress_callbacks() -> Iterator[tuple[StartCallback, ProgressCallback]]:
    """A bar driven by a stage's ``on_start`` / ``on_progress`` callbacks."""
    with progress_bar() as bar:
        tasks = []

        def on_start(description: str, total: int) -> None:
            tasks.append(bar.add_task(description, total=total))

        def on_progress(count: int) -> None:
            bar.advance(tasks[-1], count)

        yield on_start, on_progress
