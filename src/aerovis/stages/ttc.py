"""`time_to_contact`: seconds until a tracked object reaches the camera, from its growth.

Inputs: detections with track ids. Outputs: detections with `ttc_s` (and `distance_m`).
An object of size S at distance Z covers s = f S / Z pixels, so 1/s = Z / (f S) falls
linearly in time while the object approaches at a constant speed, and reaches zero at
contact. Over the last `window_s` seconds of a track (twice that when contact is more than
two windows away: slow growth needs a longer baseline), 1/s with s = sqrt(area_px) is fitted
by least squares against `t`; the line's zero gives the time to contact at the current frame,
tau = -(1/s now) / slope, without the half-window lag of a finite difference.

`ttc_s` is null while the window holds fewer than `min_samples` frames or spans less than
half of `window_s`; when the object is not approaching, the slope's relative standard error
is above `max_slope_error` (jitter), or tau exceeds `max_ttc_s`; when the object is smaller
than `min_size_px` (its growth is lost in a pixel or two of jitter); after a jump in size of
more than a fifth between frames (a merge with a neighbour or an occlusion: the window
starts again); when the box touches the frame edge; or when its width and height do not both
grow (an object coming out from behind something grows along one axis only). With a
calibration and the object's true width `size_m`, `distance_m` = fx * size_m / box width.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from pydantic import Field

from aerovis.calibration import Calibration
from aerovis.frame import Detection
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register

#: Times to contact from the width and from the height must be within this factor of the
#: area's.
AXIS_AGREEMENT = 2.0
#: A size change between two frames larger than this share is not growth (a merge with a
#: neighbour, an occlusion): the window starts again.
MAX_JUMP = 0.2
#: Beyond this many windows from contact, the fit uses this many windows of history.
LONG_WINDOWS = 2.0
#: A track unseen this many windows is forgotten.
_FORGET_WINDOWS = 4.0


class TimeToContactParams(Params):
    labels: list[str] | None = Field(None, min_length=1,
                                     description="only these labels (null: every tracked one)")
    window_s: float = Field(1.0, gt=0, le=10, description="fit window, s")
    min_samples: int = Field(8, ge=3, le=1000, description="frames the window needs")
    max_slope_error: float = Field(
        0.1, gt=0, le=1, description="largest relative standard error of the fitted slope")
    max_ttc_s: float = Field(30.0, gt=0, description="longer times to contact are null, s")
    min_size_px: float = Field(
        20.0, ge=0, description="objects smaller than this (sqrt of area_px) get null, px")
    size_m: float | None = Field(None, gt=0,
                                 description="true width of the object, m (for distance_m)")


def fit_time_to_contact(times_s: np.ndarray, sizes_px: np.ndarray,
                        max_slope_error: float = math.inf) -> float | None:
    """Time to contact at the last sample from 1/size fitted linearly in time, or None when
    the object is not approaching or the fit is too uncertain."""
    t = times_s - times_s[-1]
    u = 1.0 / sizes_px
    t_mean = t.mean()
    sxx = float(((t - t_mean) ** 2).sum())
    if sxx <= 0:
        return None
    slope = float(((t - t_mean) * (u - u.mean())).sum()) / sxx
    if slope >= 0:
        return None
    intercept = float(u.mean()) - slope * t_mean  # 1/s fitted at the last sample (t = 0)
    residuals = u - (intercept + slope * t)
    dof = len(t) - 2
    slope_se = math.sqrt(float((residuals**2).sum()) / dof / sxx) if dof > 0 else math.inf
    if slope_se > max_slope_error * -slope or intercept <= 0:
        return None
    return intercept / -slope


@register
class TimeToContact(Stage):
    name = "time_to_contact"
    summary = "Time to contact of tracked objects from their growth (and distance from size)."
    Params = TimeToContactParams
    reads = ("detections", "tracks")
    writes = ("detections", "ttc")
    stateful = True

    def __init__(self, params: TimeToContactParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._calibration: Calibration | None = None
        self.reset()

    def labels_used(self) -> frozenset[str]:
        return frozenset(self.params.labels or ())

    def reset(self) -> None:
        self._history: dict[int, deque[tuple[float, float]]] = {}
        self._last_seen: dict[int, float] = {}

    def process(self, ctx: FrameContext) -> None:
        p: TimeToContactParams = self.params
        t = ctx.frame.t
        height, width = ctx.image.shape[:2]
        for detection in ctx.detections:
            if p.labels is not None and detection.label not in p.labels:
                continue
            detection.extra["ttc_s"] = (None if t is None
                                        else self._update(detection, t, (width, height)))
            if p.size_m is not None:
                detection.extra["distance_m"] = self._distance(ctx, detection)
        if t is not None:
            self._forget(t)

    def _update(self, detection: Detection, t: float,
                frame_size: tuple[int, int]) -> float | None:
        p: TimeToContactParams = self.params
        track_id = detection.extra.get("track_id")
        if track_id is None or detection.area_px <= 0:
            return None
        window = self._history.setdefault(track_id, deque())
        self._last_seen[track_id] = t
        if self._clipped(detection, frame_size):
            window.clear()  # a box cut by the frame edge grows as it enters: not an approach
            return None
        _, _, w, h = detection.bbox
        size = math.sqrt(detection.area_px)
        if size < p.min_size_px:
            return None  # a few pixels of blob jitter swamp its growth
        if window and abs(size / window[-1][1] - 1) > MAX_JUMP:
            window.clear()  # merged with a neighbour or half hidden: start a new window
        window.append((t, size, float(w), float(h)))
        while window and window[0][0] < t - LONG_WINDOWS * p.window_s:
            window.popleft()
        samples = np.array(window)
        recent = samples[samples[:, 0] >= t - p.window_s]
        if len(recent) < p.min_samples or t - recent[0, 0] < p.window_s / 2:
            return None
        ttc = fit_time_to_contact(recent[:, 0], recent[:, 1], p.max_slope_error)
        if ttc is not None and ttc > LONG_WINDOWS * p.window_s:
            # far from contact the object grows slowly: fit the longer history, which a
            # constant speed leaves unbiased and which halves the jitter
            ttc = fit_time_to_contact(samples[:, 0], samples[:, 1], p.max_slope_error)
            recent = samples
        if ttc is None or ttc > p.max_ttc_s:
            return None
        samples = recent
        # Width and height must both grow like the area does: an object coming out from
        # behind something grows along one axis only.
        for column in (2, 3):
            along = fit_time_to_contact(samples[:, 0], samples[:, column])
            if along is None or not ttc / AXIS_AGREEMENT <= along <= ttc * AXIS_AGREEMENT:
                return None
        return round(ttc, 3)

    @staticmethod
    def _clipped(detection: Detection, frame_size: tuple[int, int]) -> bool:
        x, y, w, h = detection.bbox
        return x <= 0 or y <= 0 or x + w >= frame_size[0] or y + h >= frame_size[1]

    def _forget(self, t: float) -> None:
        horizon = t - _FORGET_WINDOWS * self.params.window_s
        for track_id in [k for k, seen in self._last_seen.items() if seen < horizon]:
            del self._last_seen[track_id]
            self._history.pop(track_id, None)

    def _distance(self, ctx: FrameContext, detection: Detection) -> float | None:
        calibration = self.setup.calibration
        width_px = detection.bbox[2]
        if calibration is None:
            ctx.warnings.append("time_to_contact: no --calibration, so distance_m is null")
            return None
        height, width = ctx.image.shape[:2]
        if self._calibration is None or self._calibration.image_size != (width, height):
            self._calibration = calibration.for_size(width, height)
        if width_px <= 0:
            return None
        return round(self._calibration.fx_px * self.params.size_m / width_px, 3)
