"""`enclosing_circle`: the smallest circle around each region, with a minimum radius filter.

Inputs: contours. Outputs: contours (with `radius_px`).
Seed 000 draws (and so trusts) an obstacle only when this radius exceeds 10 px. That rule
drops a far obstacle and means something else at every resolution; `min_radius_of_width`
states the minimum as a share of the frame's width instead, so it follows the frame size.
"""

from __future__ import annotations

from typing import Literal

import cv2
from pydantic import Field

from aerovis.stages.base import FrameContext, Params, Stage, register


class EnclosingCircleParams(Params):
    min_radius_px: float = Field(
        0.0, ge=0, description="keep regions whose circle radius is above this, px"
    )
    min_radius_of_width: float | None = Field(
        None, gt=0, lt=0.5,
        description="also drop radii at or below this share of the frame width (e.g. 0.0025: "
        "3.2 px at 1280, 1.6 px at 640)",
    )
    center: Literal["centroid", "circle"] = Field(
        "centroid", description="report the moments centroid or the circle's centre"
    )


@register
class EnclosingCircle(Stage):
    name = "enclosing_circle"
    summary = "Minimum enclosing circle of each region; drops those with too small a radius."
    Params = EnclosingCircleParams
    reads = ("contours",)
    writes = ("contours",)
    concurrent = True

    def process(self, ctx: FrameContext) -> None:
        p: EnclosingCircleParams = self.params
        low = p.min_radius_px
        if p.min_radius_of_width is not None:
            low = max(low, p.min_radius_of_width * ctx.image.shape[1])
        kept = []
        for blob in ctx.contours:
            (cx, cy), radius = cv2.minEnclosingCircle(blob.points)
            if radius <= low:
                continue
            blob.extra["radius_px"] = float(radius)
            if p.center == "circle":
                blob.center = (float(cx), float(cy))
            kept.append(blob)
        ctx.contours = kept
