"""`events`: rules that turn tracks and detections into event records.

Inputs: detections (with track ids for the per-track rules). Outputs: event records, written
after the frame's record in the same JSON-lines stream, each with `event` and what caused it.
Every rule has hysteresis, so a flickering detection gives one event, not one per flicker:

- `appeared`: a track has been seen for `for_frames` / `for_s` (once per track);
- `cleared`: a track that was seen has been unseen for `for_frames` / `for_s` (once; if the
  id comes back afterwards, it can appear again);
- `approach`: a track's `ttc_s` has been below `ttc_s_below` for `for_frames` / `for_s`;
- `inside`: a track's centre has been inside `region` ([x0, y0, x1, y1], fractions of the
  frame) for `for_frames` / `for_s`, e.g. seed 000's landing condition;
- `flag`: a frame-level flag named `name`, raised when `label` has been present (or with
  `when: absent`, absent) for `for_frames` / `for_s` and lowered when that has not been so
  for `clear_for_frames` / `clear_for_s`; each change is an event with `value`.

`approach` and `inside` fire again only after their condition failed for `clear_for_frames`
/ `clear_for_s` (default: the same as `for_*`); frames where the track is unseen do not count.
Given both `for_frames` and `for_s`, both must hold. Dwell in seconds uses the frames' `t`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from pydantic import Field, model_validator

from aerovis.debounce import Debounce, Dwell
from aerovis.frame import Detection
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register

RuleKind = Literal["appeared", "cleared", "approach", "inside", "flag"]
#: A track unseen for this many frames is forgotten (when no `cleared` rule forgets it).
_FORGET_FRAMES = 900


class EventRule(Params):
    event: RuleKind = Field(description="appeared, cleared, approach, inside or flag")
    name: str | None = Field(None, min_length=1,
                             description="the record's `event` (default: the rule's kind)")
    label: str | None = Field(None, min_length=1,
                              description="detections of this label only (null: any)")
    for_frames: int | None = Field(None, ge=0, description="condition held this many frames")
    for_s: float | None = Field(None, ge=0, description="condition held this long, s")
    clear_for_frames: int | None = Field(None, ge=0,
                                         description="condition failed this many frames to re-arm")
    clear_for_s: float | None = Field(None, ge=0, description="condition failed this long, s")
    ttc_s_below: float | None = Field(None, gt=0, description="approach: ttc_s under this, s")
    region: list[float] | None = Field(
        None, min_length=4, max_length=4,
        description="inside: [x0, y0, x1, y1] as fractions 0..1 of the frame")
    when: Literal["present", "absent"] = Field("present",
                                               description="flag: raised while present/absent")

    @model_validator(mode="after")
    def _consistent(self) -> EventRule:
        if self.event == "approach" and self.ttc_s_below is None:
            raise ValueError("an approach rule needs `ttc_s_below`, e.g. 2.0")
        if self.event == "inside":
            if self.region is None:
                raise ValueError("an inside rule needs `region: [x0, y0, x1, y1]`")
            x0, y0, x1, y1 = self.region
            if not all(0 <= v <= 1 for v in self.region) or x0 >= x1 or y0 >= y1:
                raise ValueError(f"region must be [x0, y0, x1, y1] within 0..1 with x0 < x1 and "
                                 f"y0 < y1 (got {self.region})")
        elif self.region is not None:
            raise ValueError("`region` applies to inside rules only")
        if self.event == "flag" and (self.name is None or self.label is None):
            raise ValueError("a flag rule needs `name` and `label`, e.g. "
                             "{event: flag, name: proceed, label: person}")
        if self.ttc_s_below is not None and self.event != "approach":
            raise ValueError("`ttc_s_below` applies to approach rules only")
        return self

    @property
    def key(self) -> str:
        return self.name or self.event

    def rise(self) -> Dwell:
        return Dwell(self.for_frames, self.for_s)

    def fall(self) -> Dwell:
        if self.clear_for_frames is None and self.clear_for_s is None:
            return self.rise()
        return Dwell(self.clear_for_frames, self.clear_for_s)


class EventsParams(Params):
    rules: list[EventRule] = Field(min_length=1, description="event rules, checked in order")


@dataclass
class _TrackMemory:
    """What the rules remember about one track."""

    label: str
    last_index: int
    last_t: float | None
    cleared: bool = False
    appeared: set[int] = field(default_factory=set)
    unseen: dict[int, Debounce] = field(default_factory=dict)
    conditions: dict[int, Debounce] = field(default_factory=dict)


@register
class Events(Stage):
    name = "events"
    summary = "Event records (appeared, cleared, approach, inside, flags) with hysteresis."
    Params = EventsParams
    reads = ("detections",)
    writes = ("events",)
    stateful = True

    def __init__(self, params: EventsParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        # Which method each rule needs, decided once (the rules do not change): the per-track
        # rules run for every track on every frame.
        handlers = {"appeared": self._appeared, "cleared": self._cleared,
                    "approach": self._condition, "inside": self._condition}
        self._rules = [(number, rule, None if rule.event == "flag" else handlers[rule.event])
                       for number, rule in enumerate(params.rules)]
        self.reset()

    def slots_read(self) -> tuple[str, ...]:
        kinds = {rule.event for rule in self.params.rules}
        slots = ["detections"]
        if kinds - {"flag"}:
            slots.append("tracks")
        if "approach" in kinds:
            slots.append("ttc")
        return tuple(slots)

    def labels_used(self) -> frozenset[str]:
        return frozenset(rule.label for rule in self.params.rules if rule.label)

    def reset(self) -> None:
        self._tracks: dict[int, _TrackMemory] = {}
        self._flags = [Debounce(r.rise(), r.fall()) for r in self.params.rules]

    def process(self, ctx: FrameContext) -> None:
        frame = ctx.frame
        height, width = ctx.image.shape[:2]
        seen: dict[int, Detection] = {}
        for detection in ctx.detections:
            track_id = detection.extra.get("track_id")
            if track_id is not None and track_id not in seen:
                seen[track_id] = detection
                memory = self._tracks.get(track_id)
                if memory is None:
                    memory = self._tracks[track_id] = _TrackMemory(detection.label, frame.index,
                                                                   frame.t)
                memory.last_index, memory.last_t = frame.index, frame.t
        tracks = sorted(self._tracks.items())  # the rules add and drop no track
        for number, rule, handler in self._rules:
            if handler is None:
                self._flag(ctx, number, rule)
                continue
            label = rule.label
            for track_id, memory in tracks:
                if label is not None and memory.label != label:
                    continue
                handler(ctx, number, rule, track_id, memory, seen.get(track_id),
                        (width, height))
        self._forget(frame.index)

    def _emit(self, ctx: FrameContext, rule: EventRule, **values: Any) -> None:
        ctx.events.append({"event": rule.key, **values})

    def _flag(self, ctx: FrameContext, number: int, rule: EventRule) -> None:
        present = any(d.label == rule.label for d in ctx.detections)
        changed = self._flags[number].update(present == (rule.when == "present"), ctx.frame.t)
        if changed is not None:
            self._emit(ctx, rule, label=rule.label, value=changed)

    def _appeared(self, ctx: FrameContext, number: int, rule: EventRule, track_id: int,
                  memory: _TrackMemory, detection: Detection | None,
                  size: tuple[int, int]) -> None:
        """`appeared`: once a track has been seen for the rule's dwell."""
        if number in memory.appeared:
            return
        gate = memory.conditions.get(number) or memory.conditions.setdefault(
            number, Debounce(rule.rise(), Dwell(1)))
        if gate.update(detection is not None, ctx.frame.t):
            memory.appeared.add(number)
            assert detection is not None
            self._emit(ctx, rule, track_id=track_id, label=memory.label,
                       center=list(detection.center), bbox=list(detection.bbox))

    def _cleared(self, ctx: FrameContext, number: int, rule: EventRule, track_id: int,
                 memory: _TrackMemory, detection: Detection | None,
                 size: tuple[int, int]) -> None:
        """`cleared`: once a seen track has been unseen for the rule's dwell."""
        gate = memory.unseen.get(number) or memory.unseen.setdefault(
            number, Debounce(rule.rise(), Dwell(1)))
        if gate.update(detection is None, ctx.frame.t):
            self._emit(ctx, rule, track_id=track_id, label=memory.label,
                       last_frame=memory.last_index)
            memory.cleared = True

    def _condition(self, ctx: FrameContext, number: int, rule: EventRule, track_id: int,
                   memory: _TrackMemory, detection: Detection | None,
                   size: tuple[int, int]) -> None:
        """`approach` and `inside`: a debounced condition on a seen track."""
        if detection is None:  # an unseen track holds its state
            return
        t = ctx.frame.t
        gate = memory.conditions.get(number) or memory.conditions.setdefault(
            number, Debounce(rule.rise(), rule.fall()))
        if rule.event == "approach":
            ttc = detection.extra.get("ttc_s")
            assert rule.ttc_s_below is not None
            if gate.update(ttc is not None and ttc < rule.ttc_s_below, t):
                self._emit(ctx, rule, track_id=track_id, label=memory.label, ttc_s=ttc,
                           distance_m=detection.extra.get("distance_m"))
        else:
            assert rule.region is not None
            x0, y0, x1, y1 = rule.region
            u, v = detection.center[0] / size[0], detection.center[1] / size[1]
            if gate.update(x0 <= u <= x1 and y0 <= v <= y1, t):
                self._emit(ctx, rule, track_id=track_id, label=memory.label,
                           center=list(detection.center), offset=detection.extra.get("offset"))

    def _forget(self, index: int) -> None:
        """Drop tracks a `cleared` rule has reported, and tracks unseen for very long."""
        for track_id, memory in list(self._tracks.items()):
            if memory.cleared or index - memory.last_index > _FORGET_FRAMES:
                del self._tracks[track_id]
