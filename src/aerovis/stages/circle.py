"""`enclosing_circle`: the smallest circle around each region, with a minimum radius filter.

Inputs: contours. Outputs: contours (with `radius_px`).
Seed 000 draws (and so trusts) an obstacle only when this radius exceeds 10 px.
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

    def process(self, ctx: FrameContext) -> None:
        p: EnclosingCircleParams = self.params
        kept = []
        for blob in ctx.contours:
            (cx, cy), radius = cv2.minEnclosingCircle(blob.points)
            if radius <= p.min_radius_px:
                continue
            blob.extra["radius_px"] = float(radius)
            if p.center == "circle":
                blob.center = (float(cx), float(cy))
            kept.append(blob)
        ctx.contours = kept
