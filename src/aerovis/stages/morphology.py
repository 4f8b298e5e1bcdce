"""`morphology`: erode, dilate, open or close a binary image (the mask, or the edges).

Inputs: mask or edges (`on`). Outputs: the same.
Seed 000 calls `cv2.erode(mask, None, iterations=2)`: a `None` kernel is OpenCV's 3x3
rectangle, the default here.
"""

from __future__ import annotations

from typing import Literal

import cv2
from pydantic import Field

from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register

_OPS = {
    "erode": cv2.MORPH_ERODE,
    "dilate": cv2.MORPH_DILATE,
    "open": cv2.MORPH_OPEN,
    "close": cv2.MORPH_CLOSE,
}
_SHAPES = {"rect": cv2.MORPH_RECT, "ellipse": cv2.MORPH_ELLIPSE, "cross": cv2.MORPH_CROSS}


class MorphologyParams(Params):
    op: Literal["erode", "dilate", "open", "close"] = Field(description="operation")
    kernel_px: int = Field(3, ge=1, le=255, description="kernel width and height, px")
    shape: Literal["rect", "ellipse", "cross"] = Field("rect", description="kernel shape")
    iterations: int = Field(1, ge=0, le=100, description="times the operation is applied")
    on: Literal["mask", "edges"] = Field("mask", description="which binary image to change")


@register
class Morphology(Stage):
    name = "morphology"
    summary = "Erode, dilate, open or close the binary mask with a shaped kernel."
    Params = MorphologyParams
    reads = ("mask",)
    writes = ("mask",)
    concurrent = True

    def __init__(self, params: MorphologyParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        size = (params.kernel_px, params.kernel_px)
        self._kernel = cv2.getStructuringElement(_SHAPES[params.shape], size)
        self._op = _OPS[params.op]

    def slots_read(self) -> tuple[str, ...]:
        return (self.params.on,)

    def slots_written(self) -> tuple[str, ...]:
        return (self.params.on,)

    def process(self, ctx: FrameContext) -> None:
        p: MorphologyParams = self.params
        if p.iterations == 0:
            return
        image = getattr(ctx, p.on)
        setattr(ctx, p.on, cv2.morphologyEx(image, self._op, self._kernel,
                                             iterations=p.iterations))
