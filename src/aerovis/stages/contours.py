"""`contours`: outlines of a binary image's regions, filtered by area and ranked.

Inputs: mask or edges (`on`). Outputs: contours.
Each region gets its area (`cv2.contourArea`), bounding box and moments centroid. Seed 000
keeps only the largest (`max(cnts, key=cv2.contourArea)`, first one on ties); seed 001 keeps
those above 7000 px. A minimum in square metres (`min_area_m2`) follows the distance, so a
small hole far away is not dropped the way a fixed pixel threshold drops it.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from pydantic import Field, model_validator

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register
from aerovis.stages.scale import WallScale, stage_calibration

_RETRIEVAL = {"external": cv2.RETR_EXTERNAL, "all": cv2.RETR_LIST}


class ContoursParams(Params):
    retrieval: Literal["external", "all"] = Field(
        "external", description="outer outlines only, or every outline including holes"
    )
    on: Literal["mask", "edges"] = Field("mask", description="which binary image to trace")
    min_area_px: float | None = Field(
        None, ge=0, description="keep regions whose area is above this, px^2"
    )
    max_area_px: float | None = Field(None, gt=0, description="drop regions larger, px^2")
    min_area_m2: float | None = Field(
        None, gt=0, description="keep regions above this, m^2 (needs a calibration and distance)"
    )
    calibration: str | None = Field(
        None, description="calibration file for min_area_m2 (--calibration wins)"
    )
    keep: Literal["largest", "top_k", "all"] = Field(
        "all", description="which regions go on: the largest, the k largest, or all"
    )
    k: int = Field(1, ge=1, description="how many regions `keep: top_k` keeps")

    @model_validator(mode="after")
    def _area_bounds_ordered(self) -> ContoursParams:
        low = self.min_area_px
        if self.max_area_px is not None and low is not None and self.max_area_px < low:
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
    concurrent = True

    def __init__(self, params: ContoursParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._scale = (
            WallScale(stage_calibration(params.calibration, setup, self.name))
            if params.min_area_m2 is not None else None
        )

    def slots_read(self) -> tuple[str, ...]:
        return (self.params.on,)

    def _min_area_px(self, ctx: FrameContext) -> float | None:
        """The pixel threshold for this frame: the larger of the px and the metric one."""
        p: ContoursParams = self.params
        low = p.min_area_px
        if self._scale is not None and p.min_area_m2 is not None:
            px_per_m = self._scale.px_per_m(ctx)
            if px_per_m is None:
                ctx.warnings.append("no distance for the frame: min_area_m2 not applied, "
                                    "only min_area_px")
            else:
                metric = p.min_area_m2 * px_per_m**2
                low = metric if low is None else max(low, metric)
        return low

    def uses_distance(self) -> bool:
        return self._scale is not None

    def process(self, ctx: FrameContext) -> None:
        p: ContoursParams = self.params
        image = getattr(ctx, p.on)
        found, _ = cv2.findContours(image, _RETRIEVAL[p.retrieval], cv2.CHAIN_APPROX_SIMPLE)
        blobs = [blob_from_contour(c) for c in found]
        low = self._min_area_px(ctx)
        blobs = [
            b for b in blobs
            if (low is None or b.area_px > low)
            and (p.max_area_px is None or b.area_px <= p.max_area_px)
        ]
        if p.keep == "largest":
            # max() returns the first of equal areas, as the seed's callback does.
            blobs = [max(blobs, key=lambda b: b.area_px)] if blobs else []
        elif p.keep == "top_k":
            blobs = sorted(blobs, key=lambda b: b.area_px, reverse=True)[: p.k]
        ctx.contours = blobs
