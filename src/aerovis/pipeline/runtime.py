"""Run a loaded pipeline on frames, timing each stage when asked.

A frame goes through the stages in two parts: `begin` runs the leading stages that may work
on several frames at once (`Stage.concurrent`), `finish` the rest and collects the result.
`process_frame` does both on the calling thread; the detect loop runs `begin` of upcoming
frames on worker threads (`aerovis.pipeline.workers`) so that two cores share the stages.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from aerovis.frame import Detection, Frame
from aerovis.pipeline.loader import PipelineSpec
from aerovis.stages.base import FrameContext, Stage


@dataclass(frozen=True, slots=True)
class FrameResult:
    """What the pipeline made of one frame."""

    detections: list[Detection]
    fields: dict[str, Any]
    #: Event records (`event` and its causes) from an `events` stage, in order.
    events: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class StageTiming:
    """Accumulated wall time of one stage over a run."""

    label: str
    calls: int = 0
    seconds: float = 0.0


def concurrent_prefix(stages: list[Stage]) -> int:
    """How many leading stages may run on several frames at once: concurrent ones, up to the
    first that is not (or that keeps state across frames, whatever it declares)."""
    count = 0
    for stage in stages:
        if not stage.concurrent or stage.stateful:
            break
        count += 1
    return count


@dataclass
class PipelineRunner:
    """Applies the stages of a pipeline to one frame at a time."""

    spec: PipelineSpec
    profile: bool = False
    #: Camera-to-wall distance of a frame, for the metric stages (None: unknown).
    distance_of: Callable[[Frame], float | None] | None = None
    timings: list[StageTiming] = field(init=False)
    #: How many frames raised each non-fatal warning (e.g. no distance).
    warnings: Counter[str] = field(init=False, default_factory=Counter)
    #: The `source` of the last frame processed (None: nothing since the last reset).
    _source: str | None = field(init=False, default=None)
    #: The leading stages `begin` runs (they may run on worker threads).
    concurrent_stages: int = field(init=False)
    _timing_lock: threading.Lock = field(init=False, repr=False, default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self.timings = [
            StageTiming(f"{i}:{stage.name}") for i, stage in enumerate(self.spec.stages)
        ]
        self.concurrent_stages = concurrent_prefix(self.spec.stages)

    @property
    def stateful(self) -> bool:
        """Whether any stage carries state from frame to frame (it cannot run in chunks)."""
        return any(stage.stateful for stage in self.spec.stages)

    def start_source(self) -> None:
        """Reset the stages' state across frames: a new source starts from nothing."""
        for stage in self.spec.stages:
            stage.reset()
        self._source = None

    def _follow_source(self, frame: Frame) -> None:
        """Reset the stages when the frame's record names another source than the last one:
        the images of one folder or glob are each their own source (unrelated pictures in
        general), so no track, time to contact or event spans two of them."""
        if frame.source != self._source:
            if self._source is not None:
                self.start_source()
            self._source = frame.source

    def process(self, frame: Frame) -> list[Detection]:
        """The detections of one frame."""
        return self.process_frame(frame).detections

    def process_frame(self, frame: Frame) -> FrameResult:
        """The detections of one frame and the frame-level fields its stages set."""
        return self.finish(self.begin(frame))

    def begin(self, frame: Frame) -> FrameContext:
        """A frame's context after the concurrent leading stages; safe to call for several
        frames at once on different threads."""
        distance = self.distance_of(frame) if self.distance_of is not None else None
        ctx = FrameContext(frame=frame, image=frame.image, distance_m=distance)
        self._run(ctx, 0, self.concurrent_stages)
        return ctx

    def finish(self, ctx: FrameContext) -> FrameResult:
        """Run the remaining stages on a begun frame, in frame order, and collect its result.
        The stateful stages are all among these (workers stop before the first), so the
        reset on a change of source happens here, in order."""
        self._follow_source(ctx.frame)
        self._run(ctx, self.concurrent_stages, len(self.spec.stages))
        self.warnings.update(set(ctx.warnings))
        return FrameResult(ctx.detections, ctx.fields, ctx.events)

    def _run(self, ctx: FrameContext, start: int, stop: int) -> None:
        stages = self.spec.stages
        if not self.profile:
            for index in range(start, stop):
                stages[index].process(ctx)
            return
        for index in range(start, stop):
            started = time.perf_counter()
            stages[index].process(ctx)
            elapsed = time.perf_counter() - started
            timing = self.timings[index]
            with self._timing_lock:
                timing.seconds += elapsed
                timing.calls += 1
