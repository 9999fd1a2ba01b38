"""Episode ids of parallel env copies while rows are written: shared by both collectors.

Copy i starts episode i; a copy that ends an episode takes the next unused id. Ids grow with
time, so the largest id among the rows actually written counts the stored episodes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


class EpisodeIds:
    """The current episode id of each of ``n`` copies, and how many episodes were written."""

    def __init__(self, n: int) -> None:
        self.current = np.arange(n, dtype=np.int64)
        self._next = n
        self._last_written = -1

    def write(self, writer, rows: dict[str, np.ndarray], on_progress: Callable[[int], None]):
        """Add one step of rows (``rows["episode"]`` is :attr:`current`); the writer may take
        only the first few when it fills up."""
        before = writer.written
        writer.add(rows)
        taken = writer.written - before
        self._last_written = max(self._last_written, int(self.current[:taken].max()))
        on_progress(taken)

    def restart(self, done: np.ndarray) -> None:
        """The copies ``done`` start new episodes."""
        self.current = self.current.copy()
        self.current[done] = self._next + np.arange(done.sum())
        self._next += int(done.sum())

    @property
    def count(self) -> int:
        return self._last_written + 1
