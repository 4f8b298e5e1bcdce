"""Progress of a detect run on stderr: a bar on a terminal, a plain line now and then in a log.

Both count frames across every input (`input 2/3`), and give the time left when the frames
still to come are known: for the whole run when every input's length is known, otherwise for
the current input. A CI log gets a plain line at most every `AEROVIS_PROGRESS_INTERVAL_S`
seconds (10 by default), so a long run's log is not empty until the summary.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn

from aerovis.errors import UsageError

INTERVAL_VARIABLE = "AEROVIS_PROGRESS_INTERVAL_S"
DEFAULT_INTERVAL_S = 10.0
#: Columns the bar keeps at the least, whatever the width of the names around it.
MIN_BAR_CELLS = 20


def plain_interval_s() -> float:
    """Seconds between plain progress lines, from the environment (a usage error if bad)."""
    text = os.environ.get(INTERVAL_VARIABLE)
    if text is None or not text.strip():
        return DEFAULT_INTERVAL_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise UsageError(f"{INTERVAL_VARIABLE} must be a number of seconds above 0 (got "
                         f"{text!r})", f"unset it for the default of {DEFAULT_INTERVAL_S:g} s")
    return value


@dataclass
class RunCount:
    """Frames done and expected, for the current input and for the whole run."""

    inputs: int
    totals: list[int | None]
    position: int = 0  # 1-based index of the current input; 0 before the first
    name: str = ""
    done: int = 0
    total: int | None = None
    done_overall: int = 0
    started: float = 0.0
    input_started: float = 0.0

    @classmethod
    def of(cls, totals: Sequence[int | None]) -> RunCount:
        return cls(inputs=len(totals), totals=list(totals))

    def start_input(self, name: str, total: int | None) -> None:
        now = time.monotonic()
        if self.position == 0:
            self.started = now
        if self.position < len(self.totals):
            self.totals[self.position] = total  # the source's own, final word
        self.position += 1
        self.name, self.done, self.total, self.input_started = name, 0, total, now

    def advance(self) -> None:
        self.done += 1
        self.done_overall += 1

    @property
    def total_overall(self) -> int | None:
        known = [t for t in self.totals if t is not None]
        return sum(known) if len(known) == len(self.totals) else None

    def rate(self) -> float:
        elapsed = time.monotonic() - self.started
        return self.done_overall / elapsed if elapsed > 0 else 0.0

    def seconds_left(self) -> float | None:
        """Time still to go at the run's rate so far, if what is left is known."""
        rate = self.rate()
        if rate <= 0 or self.done_overall == 0:
            return None
        overall = self.total_overall
        if overall is not None:
            return max(0, overall - self.done_overall) / rate
        if self.total is not None:
            return max(0, self.total - self.done) / rate
        return None

    def left_text(self) -> str:
        seconds = self.seconds_left()
        return "" if seconds is None else f"{_clock(seconds)} left"


def _clock(seconds: float) -> str:
    whole = round(seconds)
    return f"{whole // 3600}:{whole // 60 % 60:02d}:{whole % 60:02d}"


def _shorten(name: str, cells: int) -> str:
    """The end of a long name (the file name, not its folders), marked with an ellipsis."""
    return name if len(name) <= cells else "…" + name[-(cells - 1):]


class TerminalProgress:
    """A rich bar on a terminal: `1/3 name ━━━━ 41/150 30.1 fps 0:00:03 left`.

    The name is cut to what the terminal's width leaves after a bar of at least
    MIN_BAR_CELLS, so at 80 columns the bar still has room; the bar takes what remains."""

    def __init__(self, console: Console, totals: Sequence[int | None] = (None,)) -> None:
        self._count = RunCount.of(totals)
        self._console = console
        self._bar = Progress(
            TextColumn("{task.fields[position]}"),
            TextColumn("{task.description}"),
            BarColumn(bar_width=None),
            TextColumn("{task.fields[counted]}"),
            TextColumn("{task.fields[fps]:>5.1f} fps"),
            TextColumn("{task.fields[left]}"),
            console=console,
            transient=True,
            expand=True,
        )
        self._task: TaskID | None = None

    def __enter__(self) -> TerminalProgress:
        self._bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._bar.stop()

    def _name_cells(self, total: int | None) -> int:
        # position, the count at its widest, "000.0 fps", "0:00:00 left", the gaps between
        counted = 2 * len(str(total)) + 1 if total is not None else 8
        fixed = len(f"{self._count.inputs}/{self._count.inputs}") + counted + 9 + 12 + 5
        return max(8, self._console.width - fixed - MIN_BAR_CELLS - 1)

    def _counted(self) -> str:
        count = self._count
        total = "?" if count.total is None else str(count.total)
        return f"{count.done}/{total}"

    def start_source(self, name: str, total: int | None) -> None:
        if self._task is not None:
            self._bar.remove_task(self._task)
        self._count.start_input(name, total)
        self._task = self._bar.add_task(
            _shorten(name, self._name_cells(total)), total=total,
            position=f"{self._count.position}/{self._count.inputs}",
            counted=self._counted(), fps=0.0, left="",
        )

    def advance(self) -> None:
        if self._task is None:
            return
        self._count.advance()
        self._bar.update(self._task, advance=1, counted=self._counted(),
                         fps=self._count.rate(), left=self._count.left_text())


class PlainProgress:
    """One line on stderr at most every `interval_s` seconds, for logs that are no terminal:
    `aerovis: progress: input 1/3 flight.mp4: 410/1800 frames (410/5400 in all), 30.1
    frames/s, 0:02:46 left`."""

    def __init__(self, totals: Sequence[int | None], interval_s: float) -> None:
        self._count = RunCount.of(totals)
        self._interval_s = interval_s
        self._last = time.monotonic()

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def start_source(self, name: str, total: int | None) -> None:
        self._count.start_input(name, total)

    def advance(self) -> None:
        self._count.advance()
        now = time.monotonic()
        if now - self._last >= self._interval_s:
            self._last = now
            print(f"aerovis: progress: {self.line()}", file=sys.stderr, flush=True)

    def line(self) -> str:
        count = self._count
        total = "" if count.total is None else f"/{count.total}"
        overall = count.total_overall
        parts = [f"input {count.position}/{count.inputs} {count.name}: {count.done}{total} "
                 "frames" + (f" ({count.done_overall}/{overall} in all)"
                             if count.inputs > 1 and overall is not None else ""),
                 f"{count.rate():.1f} frames/s"]
        if count.left_text():
            parts.append(count.left_text())
        return ", ".join(parts)
