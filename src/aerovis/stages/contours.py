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


def blob_from_contour(points: np.ndarray, area_px: float | None = None) -> Blob:
    """Measure one contour: area (unless given), upright box, and moments centroid (box
    centre if flat)."""
    moments = cv2.moments(points)
    x, y, w, h = cv2.boundingRect(points)
    if moments["m00"] > 0:
        center = (moments["m10"] / moments["m00"], moments["m01"] / moments["m00"])
    else:
        center = (x + w / 2.0, y + h / 2.0)
    area = float(cv2.contourArea(points)) if area_px is None else area_px
    return Blob(points=points, area_px=area, bbox=(x, y, w, h), center=center)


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
        # Areas first, the rest of the measures only for the regions kept: an edge map can
        # hold hundreds of specks for a handful of regions above the minimum.
        low, high = self._min_area_px(ctx), p.max_area_px
        sized = [
            (area, points) for area, points in ((cv2.contourArea(c), c) for c in found)
            if (low is None or area > low) and (high is None or area <= high)
        ]
        if p.keep == "largest":
            # max() returns the first of equal areas, as the seed's callback does.
            sized = [max(sized, key=lambda pair: pair[0])] if sized else []
        elif p.keep == "top_k":
            sized = sorted(sized, key=lambda pair: pair[0], reverse=True)[: p.k]
        ctx.contours = [blob_from_contour(points, area) for area, points in sized]
