"""CPU time of each thread of this process over a piece of work, from /proc/self/task.

CPU time a frame per thread says where the work goes whatever else the machine runs (a
loaded machine stretches wall time, much less the CPU a thread spends). Threads that end
during the work (the stage workers end with each input) are sampled while they run, every
`interval_s`, so up to that much of their last moments is missed. Linux only.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

_TICKS_PER_S = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
_TASKS = Path("/proc/self/task")


def available() -> bool:
    """Whether per-thread CPU can be read here (Linux's /proc)."""
    return _TASKS.is_dir()


def _group(python_name: str | None, os_name: str) -> str:
    """The group a thread's time is reported under."""
    if python_name is not None:
        if python_name.startswith("aerovis-stages"):
            return "stage workers"
        return {"MainThread": "detect loop (main thread)",
                "aerovis-reader": "reader thread"}.get(python_name, python_name)
    if os_name.startswith("av:"):
        return "FFmpeg decoder threads"
    return "other native threads (OpenCV's pool)"


class ThreadCpu:
    """Sampled CPU seconds per thread group while `measure` runs a piece of work."""

    def __init__(self, interval_s: float = 0.02) -> None:
        self.interval_s = interval_s
        self._python_names: dict[int, str] = {}
        self._ticks: dict[int, tuple[str, int]] = {}
        self._sampler_id: int | None = None

    def _snapshot(self) -> dict[int, tuple[str, int]]:
        for thread in threading.enumerate():
            if thread.native_id is not None:
                self._python_names.setdefault(thread.native_id, thread.name)
        seen: dict[int, tuple[str, int]] = {}
        for entry in _TASKS.iterdir():
            try:
                stat = (entry / "stat").read_text()
            except OSError:  # the thread ended meanwhile
                continue
            tid = int(entry.name)
            os_name = stat[stat.index("(") + 1: stat.rindex(")")]
            fields = stat[stat.rindex(")") + 2:].split()
            ticks = int(fields[11]) + int(fields[12])  # utime + stime
            seen[tid] = (_group(self._python_names.get(tid), os_name), ticks)
        return seen

    def measure(self, work: Callable[[], T]) -> tuple[T, dict[str, float]]:
        """Run `work`; return its result and the CPU seconds each thread group spent."""
        before = self._snapshot()
        latest = dict(before)
        stop = threading.Event()

        def sample() -> None:
            self._sampler_id = threading.get_native_id()
            while not stop.wait(self.interval_s):
                latest.update(self._snapshot())

        sampler = threading.Thread(target=sample, name="thread-cpu-sampler", daemon=True)
        sampler.start()
        try:
            result = work()
        finally:
            latest.update(self._snapshot())
            stop.set()
            sampler.join()
        groups: dict[str, float] = {}
        for tid, (group, ticks) in latest.items():
            if tid == self._sampler_id:
                continue
            spent = (ticks - before.get(tid, (group, 0))[1]) / _TICKS_PER_S
            if spent > 0:
                groups[group] = groups.get(group, 0.0) + spent
        return result, groups
