"""Decode and run the concurrent leading stages of upcoming frames on worker threads.

Each worker takes the next frame from the source itself (one at a time, under a lock: a
decoder is sequential) and runs the stages on it straight away, on the same thread and core,
while the decoded picture is still in that core's cache; the detect loop finishes the frames
in order (the remaining stages, the record, the sinks). On two cores one worker decodes while
the other runs stages, and OpenCV releases the GIL in both. There is no reader thread between
the decoder and the stages: two busy threads on two cores rather than three, one hand-over a
frame instead of two, and no frame crosses to another core before its first stage
(`benchmarks/one_process.py`: 0.1-0.4 ms of CPU a 720p frame less than a reader thread feeding
the workers for `entry-points-paper`, the same within the noise for `red-obstacle-paper`).
A source iterated this way moves from thread to thread, one frame at a time, never two
threads at once (a generator may be resumed on any thread). At most `ahead` frames are in
flight, so memory stays at a few frames whatever the input's length. The contexts come out in
the order the frames came in, so the output is the same as without workers.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Protocol

from aerovis.frame import Frame
from aerovis.stages.base import FrameContext

#: More threads than cores only queue up; beyond a few the GIL-held parts dominate.
MAX_THREADS = 4


def default_threads() -> int:
    """Worker threads for the stages: one per core this process may use, at most 4."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(cores, MAX_THREADS))


class Begins(Protocol):
    """What the workers need of a runner: the concurrent leading stages of one frame."""

    def begin(self, frame: Frame) -> FrameContext: ...


@dataclass(frozen=True, slots=True)
class _Taken:
    """What one task came back with: the `order`-th frame's context, or why there is none
    (`ended`: the source had no more frames; `error`: the source or a stage raised)."""

    order: int
    ctx: FrameContext | None = None
    ended: bool = False
    error: BaseException | None = None


class StageWorkers:
    """Begun frame contexts (`begin`) of `frames`, decoded and begun `threads` at a time
    ahead of the consumer and handed out in order.

    A source that breaks off (an exception from `frames`) first hands out the frames it gave
    before, then raises; an exception from a stage is raised at that frame's turn."""

    def __init__(self, runner: Begins, frames: Iterable[Frame], threads: int,
                 ahead: int | None = None) -> None:
        self._runner = runner
        self._frames = iter(frames)
        self._ahead = max(1, ahead if ahead is not None else 2 * threads)
        self._pool = ThreadPoolExecutor(max_workers=threads,
                                        thread_name_prefix="aerovis-stages")
        self._pending: deque[Future[_Taken]] = deque()
        #: Held while a worker takes a frame from the source; guards the two fields below.
        self._source_lock = threading.Lock()
        self._taken = 0
        self._source_done = False

    def _take_and_begin(self) -> _Taken:
        """One task: the source's next frame, numbered in the order it was read, through the
        concurrent stages."""
        with self._source_lock:
            order = self._taken
            self._taken += 1
            if self._source_done:
                return _Taken(order, ended=True)
            try:
                frame = next(self._frames)
            except StopIteration:
                self._source_done = True
                return _Taken(order, ended=True)
            except Exception as error:  # the source broke off: raised at its turn
                self._source_done = True
                return _Taken(order, error=error)
        try:
            return _Taken(order, ctx=self._runner.begin(frame))
        except Exception as error:  # a stage failed: raised at this frame's turn
            return _Taken(order, error=error)

    def _submit(self) -> None:
        self._pending.append(self._pool.submit(self._take_and_begin))

    def __iter__(self) -> Iterator[FrameContext]:
        pending = self._pending
        for _ in range(self._ahead):
            self._submit()
        # Tasks number their frames when they take them, which need not be the order they
        # were submitted in: hold the ones that came back early until their turn. The tasks
        # in flight (pending or early) stay at `ahead`: one new task for each frame handed out.
        early: dict[int, _Taken] = {}
        turn = 0
        while True:
            while turn not in early:
                taken = pending.popleft().result()
                early[taken.order] = taken
            taken = early.pop(turn)
            turn += 1
            if taken.error is not None:
                raise taken.error
            if taken.ctx is None:  # the source's end
                return
            self._submit()
            yield taken.ctx

    def close(self) -> None:
        """Drop the frames not handed out yet, wait for the running ones to end, and close
        the source (its decoder is released on this thread)."""
        with self._source_lock:
            self._source_done = True
        for future in self._pending:
            future.cancel()
        self._pending.clear()
        self._pool.shutdown(wait=True)
        close = getattr(self._frames, "close", None)
        if close is not None:
            close()
