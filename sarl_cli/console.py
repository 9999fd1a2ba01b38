"""The one rich console of sarl, and how long stages show their progress.

A stage reports through a :class:`StageProgress`: ``start(description, total)`` once it knows
the whole run's size (epochs × steps, seeds × steps, transitions), ``advance(count)`` as it goes
and ``log(line)`` for what should stay on screen (an epoch's mean losses, an evaluation). Stage
code never touches rich; :func:`terminal_progress` renders those calls as one bar for the whole
run (count, rate, time left; it fits 80 columns) with the logged lines scrolling above it, the
way Lightning shows a fit. Off a terminal the bar and the lines stay quiet, so logs and pipes
see only each command's summary.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeRemainingColumn,
)
from rich.text import Text

console = Console()
err_console = Console(stderr=True)

#: Width of the bar itself; the description is cut to DESCRIPTION_WIDTH, so the whole line
#: (description, bar, count, rate, time left) fits an 80-column terminal.
BAR_WIDTH = 16
DESCRIPTION_WIDTH = 24


def _ignore(*args) -> None:
    return None


@dataclass(frozen=True)
class StageProgress:
    """What a long stage reports while it runs (each callback may be left out)."""

    start: Callable[[str, int], None] = _ignore
    advance: Callable[[int], None] = _ignore
    log: Callable[[str], None] = _ignore


#: A stage run without a display (tests, library use).
SILENT = StageProgress()


class RateColumn(ProgressColumn):
    """Units per second over rich's speed window, e.g. ``1,234/s``."""

    def render(self, task: Task) -> Text:
        speed = task.finished_speed or task.speed
        return Text("?/s" if speed is None else f"{speed:,.0f}/s", style="progress.data.speed")


def progress_bar(target: Console = err_console) -> Progress:
    """The run's bar: description, bar, count, rate and time left; hidden off a terminal."""
    return Progress(
        TextColumn(f"[bold]{{task.description:.{DESCRIPTION_WIDTH}}}"),
        BarColumn(bar_width=BAR_WIDTH),
        MofNCompleteColumn(),
        RateColumn(),
        TimeRemainingColumn(),
        console=target,
        disable=not target.is_terminal,
        transient=False,
    )


@contextmanager
def terminal_progress(target: Console = err_console) -> Iterator[StageProgress]:
    """A :class:`StageProgress` drawn on ``target``: one bar per ``start``, logged lines above."""
    with progress_bar(target) as bar:
        tasks = []

        def start(description: str, total: int) -> None:
            tasks.append(bar.add_task(description, total=total))

        def advance(count: int) -> None:
            bar.advance(tasks[-1], count)

        def log(line: str) -> None:
            if target.is_terminal:
                bar.console.print(line, highlight=False, overflow="fold")

        yield StageProgress(start, advance, log)
