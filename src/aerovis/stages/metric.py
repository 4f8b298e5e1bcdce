"""`metric_area`: each region's size in metres, and whether the drone fits through it.

Inputs: contours. Outputs: contours (with `area_m2`, `width_m`, `height_m`, `passable`).
Pinhole model: a region of A px on a wall at distance d has A * (d / f)^2 m2, f from the
calibration (fx and fy where both are known). Seed 001 scaled a pixels-per-metre ratio
linearly with distance (PPM' = PPM * DC / D'C), which is wrong: pixel area falls with the
square of the distance. A frame without a distance gets null metric fields.

`passable` asks whether the drone's cross-section plus margin fits inside the opening: the
opening's mask eroded by that rectangle (in pixels at this distance) is not empty.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from pydantic import Field

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register
from aerovis.stages.scale import WallScale, stage_calibration

NO_DISTANCE = "no distance for the frame: metric fields are null"


class Drone(Params):
    width_m: float = Field(gt=0, description="drone width, m")
    height_m: float = Field(gt=0, description="drone height, m")
    margin_m: float = Field(0.05, ge=0, description="clearance wanted on every side, m")


class MetricAreaParams(Params):
    calibration: str | None = Field(
        None, description="calibration file, relative to the pipeline (--calibration wins)"
    )
    drone: Drone | None = Field(None, description="cross-section for `passable` (null: no check)")
    optional: bool = Field(
        False, description="without any calibration, add nothing instead of refusing to run"
    )


def oriented_size_px(points: np.ndarray) -> tuple[float, float]:
    """(width, height) of the minimum-area rectangle, width being the side nearer horizontal."""
    corners = cv2.boxPoints(cv2.minAreaRect(points))
    first, second = corners[1] - corners[0], corners[2] - corners[1]
    len_first, len_second = float(np.hypot(*first)), float(np.hypot(*second))
    first_is_horizontal = abs(first[0]) >= abs(first[1])
    return (len_first, len_second) if first_is_horizontal else (len_second, len_first)


def fits_through(blob: Blob, footprint_px: tuple[float, float]) -> bool:
    """Whether a rectangle of `footprint_px` (w, h) fits inside the region's outline."""
    fw, fh = (max(1, math.ceil(v)) for v in footprint_px)
    x, y, w, h = blob.bbox
    if fw > w or fh > h:
        return False
    mask = np.zeros((h + 2, w + 2), np.uint8)
    cv2.drawContours(mask, [blob.points - np.array([x - 1, y - 1])], -1, 255, cv2.FILLED)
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

    def process(self, ctx: FrameContext) -> None:
        if self._scale is None:
            return
        drone: Drone | None = self.params.drone
        px_per_m = self._scale.px_per_m(ctx)
        if px_per_m is None and ctx.contours:
            ctx.warnings.append(NO_DISTANCE)
        for blob in ctx.contours:
            if px_per_m is None:
                blob.extra.update(area_m2=None, width_m=None, height_m=None)
                if drone is not None:
                    blob.extra["passable"] = None
                continue
            width_px, height_px = oriented_size_px(blob.points)
            blob.extra["area_m2"] = blob.area_px / px_per_m**2
            blob.extra["width_m"] = width_px / px_per_m
            blob.extra["height_m"] = height_px / px_per_m
            if drone is not None:
                footprint = ((drone.width_m + 2 * drone.margin_m) * px_per_m,
                             (drone.height_m + 2 * drone.margin_m) * px_per_m)
                blob.extra["passable"] = fits_through(blob, footprint)
