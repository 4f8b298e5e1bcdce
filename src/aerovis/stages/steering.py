"""`steering`: where each detection is relative to the image centre, for a controller.

Inputs: detections. Outputs: detections with `offset` [x, y] in -1..1 (the centre's distance
from the image centre, in half image sizes; +x right, +y down), and with a calibration (or
`--hfov-deg`) `angle_deg` [x, y] from the optical axis and `size_deg` [w, h], the angles the
box spans. Seed 000's Subscriber steered on the obstacle's x and y.
"""

from __future__ import annotations

import math

from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register


class SteeringParams(Params):
    pass


def _intrinsics(setup: StageSetup, width: int, height: int
                ) -> tuple[float, float, float, float] | None:
    """(fx, fy, cx, cy) for frames of this size from the calibration or the field of view."""
    if setup.calibration is not None:
        cal = setup.calibration.for_size(width, height)
        cx, cy = cal.principal_point()
        return cal.fx_px, cal.fy_px, cx, cy
    if setup.hfov_deg is not None:
        focal = (width / 2) / math.tan(math.radians(setup.hfov_deg) / 2)
        return focal, focal, (width - 1) / 2, (height - 1) / 2
    return None


@register
class Steering(Stage):
    name = "steering"
    summary = "Offsets from the image centre (-1..1) and, with a calibration, angles (deg)."
    Params = SteeringParams
    reads = ("detections",)
    writes = ("detections",)

    def __init__(self, params: SteeringParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._size: tuple[int, int] | None = None
        self._camera: tuple[float, float, float, float] | None = None

    def process(self, ctx: FrameContext) -> None:
        height, width = ctx.image.shape[:2]
        if self._size != (width, height):
            self._size, self._camera = (width, height), _intrinsics(self.setup, width, height)
        # the image centre and half sizes, once a frame; clamping to -1..1 written out
        # (`b if b < a else a` is min(a, b)) since this runs for every detection
        centre_u, centre_v = (width - 1) / 2, (height - 1) / 2
        half_w, half_h = width / 2, height / 2
        degrees, atan = math.degrees, math.atan
        for detection in ctx.detections:
            u, v = detection.center
            extra = detection.extra
            x = (u - centre_u) / half_w
            y = (v - centre_v) / half_h
            x = x if x < 1.0 else 1.0
            y = y if y < 1.0 else 1.0
            extra["offset"] = [x if x > -1.0 else -1.0, y if y > -1.0 else -1.0]
            if self._camera is None:
                extra["angle_deg"] = extra["size_deg"] = None
                continue
            fx, fy, cx, cy = self._camera
            extra["angle_deg"] = [degrees(atan((u - cx) / fx)), degrees(atan((v - cy) / fy))]
            _, _, w, h = detection.bbox
            extra["size_deg"] = [degrees(2 * atan(w / 2 / fx)), degrees(2 * atan(h / 2 / fy))]
