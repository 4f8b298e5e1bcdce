"""Run a loaded pipeline on frames, timing each stage when asked."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from aerovis.frame import Detection, Frame
from aerovis.pipeline.loader import PipelineSpec
from aerovis.stages.base import FrameContext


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

    def __post_init__(self) -> None:
        self.timings = [
            StageTiming(f"{i}:{stage.name}") for i, stage in enumerate(self.spec.stages)
        ]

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
        self._follow_source(frame)
        distance = self.distance_of(frame) if self.distance_of is not None else None
        ctx = FrameContext(frame=frame, image=frame.image, distance_m=distance)
        if not self.profile:
            for stage in self.spec.stages:
                stage.process(ctx)
        else:
            for stage, timing in zip(self.spec.stages, self.timings, strict=True):
                started = time.perf_counter()
                stage.process(ctx)
                timing.seconds += time.perf_counter() - started
                timing.calls += 1
        self.warnings.update(set(ctx.warnings))
        return FrameResult(ctx.detections, ctx.fields, ctx.events)
