"""The detect loop: sources through a pipeline into sinks, one record per frame.

Decoding runs a few frames ahead on a reader thread; a source that breaks mid-way (a
truncated video) ends with a warning and the next source goes on, and the run reports it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from aerovis.errors import InputError
from aerovis.frame import event_record, frame_record
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.sources.base import Source
from aerovis.sources.prefetch import Prefetcher


class Sink(Protocol):
    def write(self, record: dict[str, Any]) -> None: ...


class Progress(Protocol):
    """Progress display; the CLI gives a rich bar or nothing."""

    def start_source(self, name: str, total: int | None) -> None: ...

    def advance(self) -> None: ...


class NoProgress:
    """Progress that shows nothing."""

    def start_source(self, name: str, total: int | None) -> None:
        pass

    def advance(self) -> None:
        pass


@dataclass
class RunStats:
    """What a run did, for the summary line and the exit code."""

    frames: int = 0
    frames_with_detections: int = 0
    detections: int = 0
    events: int = 0
    seconds: float = 0.0
    read_failures: list[str] = field(default_factory=list)
    interrupted: bool = False


def run_detect(
    runner: PipelineRunner,
    sources: Sequence[Source],
    sinks: Sequence[Sink],
    progress: Progress | None = None,
    warn: Callable[[str], None] = lambda message: None,
    stop_requested: Callable[[], bool] = lambda: False,
    prefetch_depth: int = 4,
    fail: Callable[[str], None] | None = None,
) -> RunStats:
    """Process every selected frame of every source; write each frame's record to all sinks.

    `fail` reports a source that broke off (the run goes on with the next and ends with exit
    3); unlike `warn` it must not be silenced by `-q`."""
    fail = fail or warn
    progress = progress or NoProgress()
    stats = RunStats()
    started = time.perf_counter()
    for source in sources:
        progress.start_source(source.name, source.expected_frames())
        runner.start_source()
        live = getattr(source, "live", False)
        if live:
            # A live source has its own reader thread and hand-over policy; reading ahead
            # here too would only add stale frames.
            source.should_stop = stop_requested  # type: ignore[attr-defined]
        reader: Prefetcher[Any] | Iterator[Any] = (
            iter(source) if live else Prefetcher(source, depth=prefetch_depth)
        )
        try:
            for frame in reader:
                result = runner.process_frame(frame)
                detections = result.detections
                record = frame_record(frame, detections, result.fields)
                for sink in sinks:
                    sink.write(record)
                for event in result.events:  # after their frame's record, in order
                    event_line = event_record(frame, event)
                    for sink in sinks:
                        sink.write(event_line)
                stats.events += len(result.events)
                stats.frames += 1
                stats.detections += len(detections)
                stats.frames_with_detections += bool(detections)
                progress.advance()
                if stop_requested():
                    break
        except InputError as error:
            stats.read_failures.append(error.one_line())
            fail(error.one_line())
        finally:
            reader.close()  # type: ignore[union-attr]
            broken = getattr(source, "broken_frames", 0)
            if broken:
                warn(f"{source.name}: skipped {broken} broken frame(s) (lost or damaged packets)")
        if stop_requested():  # Ctrl-C: stop after the frame in hand, lines complete
            stats.interrupted = True
            break
    stats.seconds = time.perf_counter() - started
    return stats
