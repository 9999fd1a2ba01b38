"""The one rich console of sarl, and how long stages show their progress.

A stage reports through a :class:`StageProgress`: ``start(description, total)`` once it knows
the whole run's size (epochs × steps, seeds × steps, transitions), ``advance(count)`` as it goes
and ``log(line)`` for what should stay on screen (an epoch's mean losses, an evaluation). Stage
code never touches rich; :func:`terminal_progress` renders those calls as one bar for the whole
run (count, rate, time left; it fits 80 columns) with the logged lines scrolling above it, the
way Lightning shows a fit. Off a terminal (a log file, a pipe, ``nohup``) the bar is not drawn
and each logged line is printed as one plain line; :func:`stage_progress` is what a command
hands its stage: either display, or nothing with ``quiet``, with every logged line ending in
the run's elapsed time and time left (:class:`RunClock`).

Most of what sarl prints is text the user supplied: paths, env ids, wrapper specs, settings,
exception texts. Rich would read ``[red]`` or ``[/]`` in it as markup (or fail on it) and
``:x:`` as an emoji code, so both consoles have markup and emoji off, progress descriptions
and logged lines are plain text, and sarl styles its own words with :func:`line`'s
``(text, style)`` pairs. :func:`say` prints one such line unwrapped, so a long path stays whole.
"""

from __future__ import annotations

import time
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

#: Markup and emoji codes off: a string prints as it is, whatever brackets or colons it holds.
console = Console(markup=False, emoji=False)
err_console = Console(stderr=True, markup=False, emoji=False)

#: Width of the bar itself; the description is cut to DESCRIPTION_WIDTH, so the whole line
#: (description, bar, count, rate, time left) fits an 80-column terminal.
BAR_WIDTH = 16
DESCRIPTION_WIDTH = 24


def line(*parts: str | tuple[str, str]) -> Text:
    """One printed line from plain strings and ``(text, style)`` pairs; none is read as markup.

    ``line(("error:", "bold red"), " no dataset at runs/[a]")`` styles sarl's own word only.
    """
    return Text.assemble(*parts)


def say(*parts: str | tuple[str, str], err: bool = False) -> None:
    """Print :func:`line` ``(*parts)`` verbatim on stdout (stderr with ``err``): no markup, no
    emoji, no highlighting, and no line breaks inserted, so a path can be copied back whole."""
    (err_console if err else console).print(line(*parts), soft_wrap=True)


def _ignore(*args) -> None:
    return None


@dataclass(frozen=True)
class StageProgress:
    """What a long stage reports while it runs (each callback may be left out)."""

    start: Callable[[str, int], None] = _ignore
    advance: Callable[[int], None] = _ignore
    log: Callable[[str], None] = _ignore
    #: The run's total moved (fit-repr: to where early stopping would now end it).
    retotal: Callable[[int], None] = _ignore
    #: What the run is doing between advances (an evaluation under way), or None when done.
    status: Callable[[str | None], None] = _ignore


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
        # markup off: a description names the user's env (collect ale_py:ALE/Pong-v5)
        TextColumn(f"{{task.description:.{DESCRIPTION_WIDTH}}}", style="bold", markup=False),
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
        tasks, descriptions = [], []

        def start(description: str, total: int) -> None:
            tasks.append(bar.add_task(description, total=total))
            descriptions.append(description)

        def advance(count: int) -> None:
            bar.advance(tasks[-1], count)

        def log(text: str) -> None:
            if target.is_terminal:
                bar.console.print(text, markup=False, emoji=False, highlight=False, overflow="fold")

        def retotal(total: int) -> None:
            bar.update(tasks[-1], total=total)

        def status(text: str | None) -> None:
            if tasks:  # the bar's own description, or what the run does beside it now
                bar.update(tasks[-1], description=text or descriptions[-1])

        yield StageProgress(start, advance, log, retotal, status)


def clock_time(seconds: float) -> str:
    """``h:mm:ss``, as rich's bar shows time left."""
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes // 60}:{minutes % 60:02d}:{secs:02d}"


class RunClock:
    """Elapsed time and time left of the run a :class:`StageProgress` reports, from its
    ``start``, ``advance`` and ``retotal`` calls. Time left assumes the rest goes at the mean
    rate so far and runs to ``total`` (for ``fit-repr``, where early stopping would end the
    run if the loss improved no further).
    """

    def __init__(self, now: Callable[[], float] = time.monotonic) -> None:
        self.now = now
        self.started, self.total, self.done = now(), 0, 0

    def start(self, total: int) -> None:
        self.started, self.total, self.done = self.now(), total, 0

    def advance(self, count: int) -> None:
        self.done += count

    def describe(self) -> str:
        """``elapsed 0:01:02, left 0:03:10`` (``left ?`` before any progress)."""
        elapsed = self.now() - self.started
        if self.done <= 0 or self.total <= 0:
            return f"elapsed {clock_time(elapsed)}, left ?"
        left = elapsed / self.done * max(self.total - self.done, 0)
        return f"elapsed {clock_time(elapsed)}, left {clock_time(left)}"

    def wrap(self, shown: StageProgress) -> StageProgress:
        """``shown`` with this clock kept up to date and appended to every logged line."""

        def start(description: str, total: int) -> None:
            self.start(total)
            shown.start(description, total)

        def advance(count: int) -> None:
            self.advance(count)
            shown.advance(count)

        def log(text: str) -> None:
            shown.log(f"{text}  [{self.describe()}]")

        def retotal(total: int) -> None:
            self.total = total
            shown.retotal(total)

        def status(text: str | None) -> None:
            shown.status(None if text is None else f"{text}  [{self.describe()}]")

        return StageProgress(start, advance, log, retotal, status)


#: Off a terminal, a status (an evaluation under way) prints at most once in this many seconds.
STATUS_EVERY_SECONDS = 30.0


def plain_lines(
    target: Console = err_console, now: Callable[[], float] = time.monotonic
) -> StageProgress:
    """Each logged line printed whole on ``target`` (no bar, no markup, never wrapped), for
    output that is not a terminal: a log file read with ``tail -f`` sees one line per epoch,
    and a status at most every :data:`STATUS_EVERY_SECONDS` (a long evaluation shows it runs)."""
    last = [now()]

    def log(text: str) -> None:
        target.print(Text(text), soft_wrap=True, highlight=False)
        target.file.flush()

    def status(text: str | None) -> None:
        if text is not None and now() - last[0] >= STATUS_EVERY_SECONDS:
            last[0] = now()
            log(text)

    return StageProgress(log=log, status=status)


@contextmanager
def stage_progress(quiet: bool = False, target: Console = err_console) -> Iterator[StageProgress]:
    """What a command hands its stage: on a terminal the bar with logged lines above it, off
    one (a pipe, a log file) one plain line per logged line, with ``quiet`` nothing; logged
    lines end with the run's elapsed time and time left. Everything goes to ``target``
    (stderr), so the command's summary on stdout stays clean."""
    if quiet:
        yield SILENT
        return
    clock = RunClock()
    if target.is_terminal:
        with terminal_progress(target) as shown:
            yield clock.wrap(shown)
    else:
        yield clock.wrap(plain_lines(target))
