"""Run the concurrent leading stages of upcoming frames on worker threads, in frame order.

The reader thread decodes; while the detect loop finishes frame n (its remaining stages, the
record, the sinks), workers run the first stages of frames n+1, n+2, ... OpenCV releases the
GIL in its calls, so on two cores decoding, the stages of two frames and the writing overlap
instead of the stages of one frame at a time waiting for each other. At most `ahead` frames
are in flight, so memory stays at a few frames whatever the input's length. The contexts
come out in the order the frames came in, so the output is the same as without workers.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor

from aerovis.frame import Frame
from aerovis.pipeline.runtime import PipelineRunner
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


class StageWorkers:
    """Begun frame contexts (`PipelineRunner.begin`) of `frames`, computed `threads` at a
    time ahead of the consumer and handed out in order.

    A source that breaks off (an exception from `frames`) first hands out the frames it gave
    before, then raises; an exception from a stage is raised at that frame's turn."""

    def __init__(self, runner: PipelineRunner, frames: Iterable[Frame], threads: int,
                 ahead: int | None = None) -> None:
        self._runner = runner
        self._frames = frames
        self._ahead = max(1, ahead if ahead is not None else 2 * threads)
        self._pool = ThreadPoolExecutor(max_workers=threads,
                                        thread_name_prefix="aerovis-stages")
        self._pending: deque[Future[FrameContext]] = deque()

    def __iter__(self) -> Iterator[FrameContext]:
        pending = self._pending
        frames = iter(self._frames)
        while True:
            try:
                frame = next(frames)
            except StopIteration:
                break
            except Exception:
                while pending:  # the frames read before the break keep their records
                    yield pending.popleft().result()
                raise
            pending.append(self._pool.submit(self._runner.begin, frame))
            if len(pending) >= self._ahead:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()

    def close(self) -> None:
        """Drop the frames not handed out yet and wait for the running ones to end."""
        for future in self._pending:
            future.cancel()
        self._pending.clear()
        self._pool.shutdown(wait=True)
