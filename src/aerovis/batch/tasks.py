"""One task of a batch run, as a worker runs it: an input (or one piece of a long video)
through the pipeline into a JSON-lines file or into memory.

The worker keeps one pipeline runner per settings, built on its first task, so a network
loads once per worker, not once per input. Everything a task learns comes back in its
`TaskOutcome`; a task never raises for a user's mistake, it reports it.
"""

from __future__ import annotations

import io
import os
import resource
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from aerovis.batch.chunks import FrameMark, Piece, PieceSource
from aerovis.batch.inputs import InputItem
from aerovis.batch.settings import RunSettings
from aerovis.errors import AerovisError
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.run import run_detect
from aerovis.sinks.events_only import EventsOnly
from aerovis.sinks.jsonl import JsonlSink
from aerovis.sources.base import Source
from aerovis.sources.images import ImageSequenceSource
from aerovis.sources.video import VideoSource

#: Seconds between progress reports of a task.
REPORT_INTERVAL_S = 0.25


@dataclass(frozen=True)
class Task:
    """An input, or one piece of it, and where its lines go (None: back in the outcome)."""

    id: int
    item: InputItem
    piece: Piece | None = None
    destination: str | None = None


@dataclass
class TaskOutcome:
    """What a task did; `lines` holds the output when the task had no destination."""

    task_id: int
    status: str = "done"  # done | failed | interrupted
    error: str | None = None
    #: The failure was a bug (exit 1), not a bad input.
    internal: bool = False
    frames: int = 0
    detections: int = 0
    frames_with_detections: int = 0
    events: int = 0
    seconds: float = 0.0
    #: CPU time of the worker process over the task (all its threads), seconds.
    cpu_seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)
    #: `--profile`: (stage label, calls, seconds) in pipeline order.
    timings: list[tuple[str, int, float]] = field(default_factory=list)
    runner_warnings: dict[str, int] = field(default_factory=dict)
    lines: bytes | None = None
    head: FrameMark | None = None
    tail: FrameMark | None = None
    peak_rss_mib: float = 0.0


class _Reporter:
    """The runner's progress protocol, forwarded as (task id, frames so far) now and then."""

    def __init__(self, task_id: int, report: Callable[[int, str, int], None]) -> None:
        self._task_id = task_id
        self._report = report
        self._frames = 0
        self._last = time.monotonic()

    def start_source(self, name: str, total: int | None) -> None:
        self._report(self._task_id, "total", -1 if total is None else total)

    def advance(self) -> None:
        self._frames += 1
        now = time.monotonic()
        if now - self._last >= REPORT_INTERVAL_S:
            self._last = now
            self._report(self._task_id, "frames", self._frames)

    def finish(self) -> None:
        self._report(self._task_id, "frames", self._frames)


_RUNNERS: dict[str, PipelineRunner] = {}


def _runner(settings: RunSettings) -> PipelineRunner:
    key = f"{settings.fingerprint()}:{settings.profile}"
    runner = _RUNNERS.get(key)
    if runner is None:
        runner = PipelineRunner(settings.load_pipeline(), profile=settings.profile,
                                distance_of=settings.distance_of())
        _RUNNERS[key] = runner
    for timing in runner.timings:  # the counts of this task only
        timing.calls, timing.seconds = 0, 0.0
    runner.warnings.clear()
    return runner


def _source(task: Task, settings: RunSettings) -> Source:
    item = task.item
    if item.kind == "images":
        return ImageSequenceSource(item.name, list(item.paths), settings.selection)
    if task.piece is not None and task.piece.count > 1:
        return PieceSource(item.paths[0], task.piece, name=item.name,
                           decoder_threads=settings.decoder_threads)
    return VideoSource(item.paths[0], settings.selection, name=item.name,
                       decoder_threads=settings.decoder_threads)


def peak_rss_mib() -> float:
    """This process's peak resident memory so far (Linux reports KiB)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1 << 20) if sys.platform == "darwin" else peak / 1024


def run_task(
    settings: RunSettings, task: Task, report: Callable[[int, str, int], None],
    stop_requested: Callable[[], bool] = lambda: False,
) -> TaskOutcome:
    """Run one task to the end (or to a stop); never raises for a bad input."""
    outcome = TaskOutcome(task.id)
    started, cpu_started = time.perf_counter(), time.process_time()
    memory = io.StringIO() if task.destination is None else None
    sink: JsonlSink | None = None
    try:
        runner = _runner(settings)
        source = _source(task, settings)
        sink = (JsonlSink(memory) if memory is not None
                else JsonlSink.to_file(Path(task.destination)))  # type: ignore[arg-type]
        progress = _Reporter(task.id, report)
        failures: list[str] = []
        stats = run_detect(runner, [source], [EventsOnly(sink) if settings.events_only
                                               else sink],
                           progress=progress, warn=outcome.warnings.append,
                           stop_requested=stop_requested, fail=failures.append,
                           stage_threads=settings.stage_threads,
                           prefetch_depth=settings.read_ahead_frames)
        progress.finish()
        outcome.frames, outcome.detections = stats.frames, stats.detections
        outcome.frames_with_detections, outcome.events = stats.frames_with_detections, stats.events
        if stats.read_failures:
            outcome.status, outcome.error = "failed", stats.read_failures[0]
        elif stats.interrupted:
            outcome.status, outcome.error = "interrupted", "stopped by a signal"
        outcome.timings = [(t.label, t.calls, t.seconds) for t in runner.timings]
        outcome.runner_warnings = dict(runner.warnings)
        if isinstance(source, PieceSource):
            outcome.head, outcome.tail = source.head, source.tail
    except AerovisError as error:
        outcome.status, outcome.error = "failed", error.one_line()
    except KeyboardInterrupt:
        outcome.status, outcome.error = "interrupted", "stopped by a signal"
    except Exception as error:
        if os.environ.get("AEROVIS_DEBUG"):
            traceback.print_exc()
        outcome.status, outcome.internal = "failed", True
        outcome.error = (f"internal error: {type(error).__name__}: {error} (set AEROVIS_DEBUG=1 "
                         "for the traceback and please report it)")
    finally:
        if sink is not None:
            sink.close()
    if memory is not None:
        outcome.lines = memory.getvalue().encode("utf-8")
    outcome.seconds = time.perf_counter() - started
    outcome.cpu_seconds = time.process_time() - cpu_started
    outcome.peak_rss_mib = round(peak_rss_mib(), 1)
    return outcome

