"""The recent samples of one track, in time order, kept in a numpy buffer so that a fit over
them needs no conversion from Python objects each frame."""

from __future__ import annotations

from bisect import bisect_left

import numpy as np


class SampleWindow:
    """Rows of floats (the first column a time, never decreasing) appended one per frame and
    dropped from the old end; `rows` is a view, valid until the next append. The times are
    also kept in a Python list, where finding where a window starts is a bisection without
    numpy's per-call overhead."""

    def __init__(self, columns: int, capacity: int = 64) -> None:
        self._data = np.empty((capacity, columns))
        self._times: list[float] = []
        self._start = 0
        self._end = 0

    def __len__(self) -> int:
        return self._end - self._start

    def clear(self) -> None:
        self._start = self._end = 0
        self._times.clear()

    def append(self, row: tuple[float, ...]) -> None:
        if self._end == len(self._data):
            kept = self._end - self._start
            if self._start < len(self._data) // 2:  # mostly full: make room
                grown = np.empty((2 * len(self._data), self._data.shape[1]))
                grown[:kept] = self._data[self._start:self._end]
                self._data = grown
            else:
                self._data[:kept] = self._data[self._start:self._end]
            del self._times[:self._start]
            self._start, self._end = 0, kept
        self._data[self._end] = row
        self._times.append(row[0])
        self._end += 1

    def drop_before(self, time: float) -> None:
        """Forget the rows older than `time`."""
        self._start = bisect_left(self._times, time, self._start, self._end)

    def first_time(self, since: float | None = None) -> float:
        """The time of the first row (from `since` on, if given); the window must not be
        empty from there."""
        start = self._start if since is None else bisect_left(self._times, since, self._start,
                                                                self._end)
        return self._times[start]

    def count(self, since: float) -> int:
        """How many rows are from `since` on."""
        return self._end - bisect_left(self._times, since, self._start, self._end)

    def rows(self, since: float | None = None) -> np.ndarray:
        """The rows (from `since` on, if given), oldest first."""
        start = self._start if since is None else bisect_left(self._times, since, self._start,
                                                                self._end)
        return self._data[start:self._end]
