"""`contours`: outlines of the mask's regions, filtered by area and ranked.

Inputs: mask. Outputs: contours.
Each region gets its area (`cv2.contourArea`), bounding box and moments centroid; seed 000
keeps only the largest (`max(cnts, key=cv2.contourArea)`, first one on ties).
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from pydantic import Field, model_validator

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, register

_RETRIEVAL = {"external": cv2.RETR_EXTERNAL, "all": cv2.RETR_LIST}


class ContoursParams(Params):
    retrieval: Literal["external", "all"] = Field(
        "external", description="outer outlines only, or every outline including holes"
    )
    min_area_px: float = Field(0.0, ge=0, description="drop regions smaller than this, px^2")
    max_area_px: float | None = Field(None, gt=0, description="drop regions larger, px^2")
    keep: Literal["largest", "top_k", "all"] = Field(
        "all", description="which regions go on: the largest, the k largest, or all"
    )
    k: int = Field(1, ge=1, description="how many regions `keep: top_k` keeps")

    @model_validator(mode="after")
    def _area_bounds_ordered(self) -> ContoursParams:
        if self.max_area_px is not None and self.max_area_px < self.min_area_px:
            raise ValueError("max_area_px must not be below min_area_px")
        return self


def blob_from_contour(points: np.ndarray) -> Blob:
    """Measure one contour: area, upright box, and moments centroid (box centre if flat)."""
    moments = cv2.moments(points)
    x, y, w, h = cv2.boundingRect(points)
    if moments["m00"] > 0:
        center = (moments["m10"] / moments["m00"], moments["m01"] / moments["m00"])
    else:
        center = (x + w / 2.0, y + h / 2.0)
    return Blob(points=points, area_px=float(cv2.contourArea(points)), bbox=(x, y, w, h),
                center=center)


@register
class Contours(Stage):
    name = "contours"
    summary = "Outlines of the mask's regions with area, box and centroid; filter and rank."
    Params = ContoursParams
    reads = ("mask",)
    writes = ("contours",)

    def process(self, ctx: FrameContext) -> None:
        p: ContoursParams = self.params
        found, _ = cv2.findContours(ctx.mask, _RETRIEVAL[p.retrieval], cv2.CHAIN_APPROX_SIMPLE)
        blobs = [blob_from_contour(c) for c in found]
        blobs = [
            b for b in blobs
            if b.area_px >= p.min_area_px and (p.max_area_px is None or b.area_px <= p.max_area_px)
        ]
        if p.keep == "largest":
            # max() returns the first of equal areas, as the seed's callback does.
            blobs = [max(blobs, key=lambda b: b.area_px)] if blobs else []
        elif p.keep == "top_k":
            blobs = sorted(blobs, key=lambda b: b.area_px, reverse=True)[: p.k]
        ctx.contours = blobs
