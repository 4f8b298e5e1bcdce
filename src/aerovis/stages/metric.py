"""`metric_area`: each region's size in metres, and whether the drone fits through it.

Inputs: contours. Outputs: contours (with `area_m2`, `width_m`, `height_m`, `passable`).
Pinhole model: a region of A px on a wall at distance d has A * (d / f)^2 m2, f from the
calibration (fx and fy where both are known). Seed 001 scaled a pixels-per-metre ratio
linearly with distance (PPM' = PPM * DC / D'C), which is wrong: pixel area falls with the
square of the distance. A frame without a distance gets null metric fields.

Outlines are measured on the wall plane (aerovis.wall): facing the wall that is exactly the
pinhole formula; on a turned wall (`wall_yaw_deg`, or estimated from the frame's windows with
`estimate_yaw_from`, and from long horizontal lines of the wall with
`yaw_lines_min_fraction`: brick courses give a wall without windows its yaw too) it accounts
for the depth changing across the picture.

`passable` asks whether the drone's cross-section plus margin fits inside the opening: the
opening, drawn on the wall at 1 cm per pixel, eroded by that rectangle is not empty.
With `min_side_m`, a region whose shorter side on the wall is smaller is dropped: in pixels
a single brick off the wall's colour looks like a far window, in metres it is 6.5 cm tall.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from pydantic import Field

from aerovis.calibration import Calibration
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register
from aerovis.stages.scale import WallScale, stage_calibration
from aerovis.wall import estimate_yaw_tan, polygon_area, to_wall, wall_lines

NO_DISTANCE = "no distance for the frame: metric fields are null"


class Drone(Params):
    width_m: float = Field(gt=0, le=100, description="drone width, m")
    height_m: float = Field(gt=0, le=100, description="drone height, m")
    margin_m: float = Field(0.05, ge=0, le=100, description="clearance wanted on every side, m")


class MetricAreaParams(Params):
    calibration: str | None = Field(
        None, description="calibration file, relative to the pipeline (--calibration wins)"
    )
    drone: Drone | None = Field(None, description="cross-section for `passable` (null: no check)")
    optional: bool = Field(
        False, description="without any calibration, add nothing instead of refusing to run"
    )
    wall_yaw_deg: float = Field(
        0.0, ge=-60, le=60, description="yaw of the wall against the camera, degrees"
    )
    estimate_yaw_from: str | None = Field(
        None, description="estimate the yaw per frame from regions with this label (4 vertices)"
    )
    yaw_lines_min_fraction: float | None = Field(
        None, gt=0, le=1,
        description="also estimate it from straight horizontal lines of the wall at least this "
        "fraction of the frame width long (brick courses, siding, sills), found in the decoded "
        "frame (null: off)",
    )
    min_side_m: float | None = Field(
        None, gt=0,
        description="drop regions whose shorter side on the wall is under this, m: one brick "
        "or a course of them that the mask took for glass (null: keep all; frames without a "
        "distance keep all)",
    )


#: Resolution of the wall drawing used for `passable` (coarser for openings over 20 m).
_PASS_GRID_PER_M = 100.0
_PASS_GRID_MAX_PX = 2000


def oriented_size(points: np.ndarray) -> tuple[float, float]:
    """(width, height) of the minimum-area rectangle, width being the side nearer horizontal."""
    corners = cv2.boxPoints(cv2.minAreaRect(points.astype(np.float32)))
    first, second = corners[1] - corners[0], corners[2] - corners[1]
    len_first, len_second = float(np.hypot(*first)), float(np.hypot(*second))
    first_is_horizontal = abs(first[0]) >= abs(first[1])
    return (len_first, len_second) if first_is_horizontal else (len_second, len_first)


def fits_through(outline_m: np.ndarray, footprint_m: tuple[float, float]) -> bool:
    """Whether a rectangle of `footprint_m` (w, h) fits inside an outline given in metres."""
    extent = float((outline_m.max(axis=0) - outline_m.min(axis=0)).max())
    per_m = min(_PASS_GRID_PER_M, _PASS_GRID_MAX_PX / max(extent, 1e-9))  # bounded memory
    grid = outline_m * per_m
    low = grid.min(axis=0)
    width, height = (math.ceil(v) + 3 for v in grid.max(axis=0) - low)
    fw, fh = (max(1, math.ceil(v * per_m)) for v in footprint_m)
    if fw > width or fh > height:
        return False
    mask = np.zeros((height, width), np.uint8)
    cv2.fillPoly(mask, [np.round(grid - low + 1).astype(np.int32)], 255)
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (fw, fh))
    return bool(cv2.erode(mask, kernel, borderValue=0).any())


@register
class MetricArea(Stage):
    name = "metric_area"
    summary = "Area, width and height in metres (pinhole model) and whether the drone passes."
    Params = MetricAreaParams
    reads = ("contours",)
    writes = ("contours",)

    def __init__(self, params: MetricAreaParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        uncalibrated = setup.calibration is None and params.calibration is None
        self._scale = None if uncalibrated and params.optional else WallScale(
            stage_calibration(params.calibration, setup, self.name)
        )

    def _yaw_tan(self, ctx: FrameContext, calibration: Calibration) -> float:
        p: MetricAreaParams = self.params
        if p.estimate_yaw_from is not None or p.yaw_lines_min_fraction is not None:
            shapes = [(b.points, b.approx) for b in ctx.contours
                      if b.label == p.estimate_yaw_from and b.approx is not None
                      and len(b.approx) == 4]
            lines = []
            if p.yaw_lines_min_fraction is not None:
                # From the decoded frame: a blur before the mask wipes out mortar joints.
                picture = ctx.frame.image
                gray = cv2.cvtColor(picture, cv2.COLOR_BGR2GRAY) if picture.ndim == 3 \
                    else picture
                lines = wall_lines(gray, p.yaw_lines_min_fraction * gray.shape[1])
            estimate = estimate_yaw_tan(shapes, calibration, lines)
            if estimate is not None:
                return estimate
        return math.tan(math.radians(p.wall_yaw_deg))

    def uses_distance(self) -> bool:
        return self._scale is not None

    def process(self, ctx: FrameContext) -> None:
        if self._scale is None:
            return
        drone: Drone | None = self.params.drone
        calibration = self._scale.calibration_for(ctx)
        distance = ctx.distance_m
        if distance is None and ctx.contours:
            ctx.warnings.append(NO_DISTANCE)
        yaw_tan = self._yaw_tan(ctx, calibration) if distance is not None else 0.0
        for blob in ctx.contours:
            if distance is None:
                blob.extra.update(area_m2=None, width_m=None, height_m=None, wall_yaw_deg=None)
                if drone is not None:
                    blob.extra["passable"] = None
                continue
            outline = to_wall(blob.points, calibration, distance, yaw_tan)
            blob.extra["area_m2"] = polygon_area(outline)
            blob.extra["width_m"], blob.extra["height_m"] = oriented_size(outline)
            blob.extra["wall_yaw_deg"] = math.degrees(math.atan(yaw_tan))
            if drone is not None:
                footprint = (drone.width_m + 2 * drone.margin_m,
                             drone.height_m + 2 * drone.margin_m)
                blob.extra["passable"] = fits_through(outline, footprint)
        if distance is not None and self.params.min_side_m is not None:
            ctx.contours = [b for b in ctx.contours
                            if min(b.extra["width_m"], b.extra["height_m"])
                            >= self.params.min_side_m]
