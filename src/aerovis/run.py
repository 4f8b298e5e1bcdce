"""The detect loop: sources through a pipeline into sinks, one record per frame.

A file's upcoming frames are decoded and run through the pipeline's concurrent leading stages
on worker threads (one per core); without such stages a reader thread decodes a few frames
ahead. Records keep frame order.
A source that breaks mid-way (a truncated video) ends with a warning and the next source goes
on, and the run reports it.
A live stream that goes quiet ends the same way: UDP carries no end of stream, so a sender
that stopped and a lost link look alike, and the run reports the loss (exit 4) after its
summary; `--max-frames` is how a run on a finite stream ends normally.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from aerovis.errors import InputError, StreamError
from aerovis.frame import event_record, frame_record
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.workers import StageWorkers, default_threads
from aerovis.sinks.frames import FrameSink, deliver, frame_sink_flags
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
    streams_lost: list[str] = field(default_factory=list)
    interrupted: bool = False


def run_detect(
    runner: PipelineRunner,
    sources: Sequence[Source],
    sinks: Sequence[Sink | FrameSink],
    progress: Progress | None = None,
    warn: Callable[[str], None] = lambda message: None,
    stop_requested: Callable[[], bool] = lambda: False,
    prefetch_depth: int = 4,
    fail: Callable[[str], None] | None = None,
    stage_threads: int | None = None,
) -> RunStats:
    """Process every selected frame of every source; write each frame's record to all sinks.

    `fail` reports a source that broke off (the run goes on with the next and ends with exit
    3); unlike `warn` it must not be silenced by `-q`. `stage_threads` worker threads run the
    pipeline's concurrent leading stages of a file source's upcoming frames (None: one per
    core; 0: every stage on this thread). A file's frames are decoded `prefetch_depth`
    ahead on a reader thread (0: inline on this thread, as a one-core batch worker does)."""
    fail = fail or warn
    threads = default_threads() if stage_threads is None else stage_threads
    picture_sinks = frame_sink_flags(sinks)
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
        # With stage workers, the workers decode too (each the frame it runs stages on);
        # otherwise a reader thread decodes ahead of this one, or (prefetch_depth 0: a
        # one-core batch worker) this thread decodes inline.
        use_workers = not live and threads > 0 and runner.concurrent_stages > 0
        reader: Prefetcher[Any] | Iterator[Any] | None = (
            None if use_workers else iter(source) if live or prefetch_depth <= 0
            else Prefetcher(source, depth=prefetch_depth)
        )
        workers = StageWorkers(runner, source, threads) if use_workers else None
        contexts = (iter(workers) if workers is not None
                    else (runner.begin(frame) for frame in reader))  # type: ignore[union-attr]
        frames_before = stats.frames
        try:
            for ctx in contexts:
                result = runner.finish(ctx)
                frame = ctx.frame
                detections = result.detections
                record = frame_record(frame, detections, result.fields)
                deliver(sinks, frame, record, picture_sinks)
                for event in result.events:  # after their frame's record, in order
                    event_line = event_record(frame, event)
                    for sink, pictures in zip(sinks, picture_sinks, strict=True):
                        if not pictures:  # pictures carry no events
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
        except StreamError as error:
            stats.streams_lost.append(error.one_line())
            fail(error.one_line())
        finally:
            if workers is not None:
                workers.close()
            if reader is not None:
                reader.close()  # type: ignore[union-attr]
            _report_stream_losses(source, warn)
        if stats.frames == frames_before and not live and not stop_requested():
            _warn_nothing_selected(source, warn)
        if stop_requested():  # Ctrl-C: stop after the frame in hand, lines complete
            stats.interrupted = True
            break
    stats.seconds = time.perf_counter() - started
    return stats


def _report_stream_losses(source: Source, warn: Callable[[str], None]) -> None:
    """Frames a live stream lost: before its first keyframe, or to lost or damaged packets."""
    early = getattr(source, "before_keyframe", 0)
    if early:
        warn(f"{source.name}: skipped {early} frame(s) that arrived before the first keyframe "
             "(joined mid-stream)")
    broken = getattr(source, "broken_frames", 0)
    if broken:
        warn(f"{source.name}: skipped {broken} broken frame(s) (lost or damaged packets)")
    for note in getattr(source, "stream_report", list)():
        warn(f"{source.name}: {note}")


def _warn_nothing_selected(source: Source, warn: Callable[[str], None]) -> None:
    """A file source that gave no record: say why rather than exit 0 in silence."""
    selection = getattr(source, "selection", None)
    start = getattr(selection, "start", 0)
    # A piece of a split video (batch --chunk-frames) past the video's real end is no
    # --start of the user's: the container's count overstated the frames.
    if start and getattr(source, "piece", None) is None:
        total = getattr(source, "frame_count", None) or len(getattr(source, "paths", ()))
        size = f" of {total} frame(s)" if total else ""
        warn(f"{source.name}: no frame processed: --start {start} is at or beyond its "
             f"end{size}")
