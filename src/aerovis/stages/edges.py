"""`canny`: Canny edge map of the grayscale frame.

Inputs: gray. Outputs: edges.
OpenCV takes the two hysteresis thresholds in either order (seed 001 passes 172, 30).
"""

from __future__ import annotations

from typing import Literal

import cv2
from pydantic import Field

from aerovis.stages.base import FrameContext, Params, Stage, register


class CannyParams(Params):
    threshold1: float = Field(100.0, ge=0, description="first hysteresis threshold")
    threshold2: float = Field(200.0, ge=0, description="second hysteresis threshold")
    aperture_px: Literal[3, 5, 7] = Field(3, description="Sobel aperture, px")
    l2_gradient: bool = Field(False, description="use the exact L2 gradient magnitude")


@register
class Canny(Stage):
    name = "canny"
    summary = "Canny edges of the grayscale frame."
    Params = CannyParams
    reads = ("gray",)
    writes = ("edges",)
    concurrent = True

    def process(self, ctx: FrameContext) -> None:
        p: CannyParams = self.params
        ctx.edges = cv2.Canny(ctx.gray, p.threshold1, p.threshold2, apertureSize=p.aperture_px,
                              L2gradient=p.l2_gradient)
