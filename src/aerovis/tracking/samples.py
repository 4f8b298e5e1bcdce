"""The recent samples of one track, in time order, kept in a numpy buffer so that a fit over
them needs no conversion from Python objects each frame."""

from __future__ import annotations

import numpy as np


class SampleWindow:
    """Rows of floats (the first column a time, never decreasing) appended one per frame and
    dropped from the old end; `rows` is a view, valid until the next append."""

    def __init__(self, columns: int, capacity: int = 64) -> None:
        self._data = np.empty((capacity, columns))
        self._start = 0
        self._end = 0

    def __len__(self) -> int:
        return self._end - self._start

    def clear(self) -> None:
        self._start = self._end = 0

    def append(self, row: tuple[float, ...]) -> None:
        if self._end == len(self._data):
            kept = self._end - self._start
            if self._start < len(self._data) // 2:  # mostly full: make room
                grown = np.empty((2 * len(self._data), self._data.shape[1]))
                grown[:kept] = self._data[self._start:self._end]
                self._data = grown
            else:
                self._data[:kept] = self._data[self._start:self._end]
            self._start, self._end = 0, kept
        self._data[self._end] = row
        self._end += 1

    def drop_before(self, time: float) -> None:
        """Forget the rows older than `time`."""
        times = self._data[self._start:self._end, 0]
        self._start += int(times.searchsorted(time, side="left"))

    def rows(self, since: float | None = None) -> np.ndarray:
        """The rows (from `since` on, if given), oldest first."""
        rows = self._data[self._start:self._end]
        if since is None:
            return rows
        return rows[int(rows[:, 0].searchsorted(since, side="left")):]
