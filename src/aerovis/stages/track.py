"""`track`: stable ids for detections across the frames of a source.

Inputs: detections. Outputs: detections with `track_id`, `age_frames`, `velocity_px_s`.
Each label is tracked on its own: a constant-velocity Kalman filter per object predicts its
box, and predicted boxes are matched to the frame's detections by overlap and centre distance
with an optimal assignment. An id is reported once a track has `min_hits` consecutive
detections (before that `track_id` is null); an unmatched track coasts on its prediction for
`max_age_frames` frames of the source (or `max_age_s`), so an object hidden for a few frames
keeps its id. Time comes from the frames' `t`; on a live stream dropped frames only lengthen
the step, and `max_age_frames` counts them too (frame indices count every decoded frame).
"""

from __future__ import annotations

from pydantic import Field

from aerovis.frame import Detection
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register
from aerovis.tracking.tracker import NOMINAL_FPS, Tracker, TrackerSettings


class TrackParams(Params):
    labels: list[str] | None = Field(None, min_length=1,
                                     description="track only these labels (null: every label)")
    min_hits: int = Field(3, ge=1, le=100,
                          description="consecutive detections before an id is reported")
    max_age_frames: int = Field(15, ge=0, le=10000,
                                description="frames a track may go unseen before it is dropped")
    max_age_s: float | None = Field(None, gt=0,
                                    description="seconds a track may go unseen (also), s")
    min_iou: float = Field(0.1, ge=0, le=1,
                           description="least overlap of predicted and detected box to match")
    max_distance_diag: float = Field(
        1.0, gt=0, le=10,
        description="or centre distance at most this many predicted box diagonals")


@register
class Track(Stage):
    name = "track"
    summary = "Stable track ids, age and velocity for detections (Kalman filter + assignment)."
    Params = TrackParams
    reads = ("detections",)
    writes = ("detections", "tracks")
    stateful = True

    def __init__(self, params: TrackParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._settings = TrackerSettings(params.min_hits, params.max_age_frames,
                                         params.max_age_s, params.min_iou,
                                         params.max_distance_diag)
        self.reset()

    def labels_used(self) -> frozenset[str]:
        return frozenset(self.params.labels or ())

    def reset(self) -> None:
        self._trackers: dict[str, Tracker] = {}
        self._next_id = [1]

    def process(self, ctx: FrameContext) -> None:
        frame = ctx.frame
        has_time = frame.t is not None
        time_s = frame.t if frame.t is not None else frame.index / NOMINAL_FPS
        wanted = self.params.labels
        height, width = ctx.image.shape[:2]
        by_label: dict[str, list[Detection]] = {}
        for detection in ctx.detections:
            if wanted is None or detection.label in wanted:
                group = by_label.get(detection.label)
                if group is None:
                    by_label[detection.label] = [detection]
                else:
                    group.append(detection)
        labels = by_label.keys() | self._trackers.keys()
        for label in sorted(labels) if len(labels) > 1 else labels:
            detections = by_label.get(label, [])
            tracker = self._trackers.get(label)
            if tracker is None:
                tracker = self._trackers[label] = Tracker(self._settings, self._next_id)
            boxes = []
            for detection in detections:
                x, y, w, h = detection.bbox
                boxes.append((x + w / 2, y + h / 2, float(w if w > 1 else 1),
                              float(h if h > 1 else 1)))
            matches = tracker.step(frame.index, time_s, boxes, (width, height))
            for detection, match in zip(detections, matches, strict=True):
                extra = detection.extra
                extra["track_id"] = match.track_id
                extra["age_frames"] = match.age_frames
                extra["velocity_px_s"] = (
                    [round(match.velocity_px_s[0], 1), round(match.velocity_px_s[1], 1)]
                    if has_time and match.track_id is not None else None)
