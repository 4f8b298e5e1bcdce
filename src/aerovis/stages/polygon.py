"""`polygon`: simplify each outline with approxPolyDP and count its vertices.

Inputs: contours. Outputs: contours (with `vertices` and `polygon`), polygons.
Seed 001 uses epsilon = 0.01 of the perimeter, takes the bounding box of the simplified
polygon, and reports the box's centre.
"""

from __future__ import annotations

from typing import Literal

import cv2
from pydantic import Field

from aerovis.stages.base import FrameContext, Params, Stage, register


class PolygonParams(Params):
    epsilon_fraction: float = Field(
        0.01, gt=0, le=0.5, description="approxPolyDP tolerance as a fraction of the perimeter"
    )
    hull: bool = Field(False, description="simplify the convex hull instead of the outline")
    center: Literal["keep", "bbox"] = Field(
        "keep", description="keep the centroid, or use the polygon's bounding-box centre"
    )


@register
class Polygon(Stage):
    name = "polygon"
    summary = "Simplified polygon of each outline (approxPolyDP); vertex count and points."
    Params = PolygonParams
    reads = ("contours",)
    writes = ("contours", "polygons")
    concurrent = True

    def process(self, ctx: FrameContext) -> None:
        p: PolygonParams = self.params
        for blob in ctx.contours:
            outline = cv2.convexHull(blob.points) if p.hull else blob.points
            approx = cv2.approxPolyDP(outline, p.epsilon_fraction * cv2.arcLength(outline, True),
                                      True)
            blob.approx = approx
            blob.bbox = tuple(int(v) for v in cv2.boundingRect(approx))  # type: ignore[assignment]
            if p.center == "bbox":
                x, y, w, h = blob.bbox
                blob.center = (x + w / 2.0, y + h / 2.0)
            blob.extra["vertices"] = len(approx)
            blob.extra["polygon"] = approx.reshape(-1, 2).tolist()
