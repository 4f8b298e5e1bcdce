"""`blur` and `gray`: smoothing and grayscale conversion before edge detection.

blur: Inputs image. Outputs image (a smoothed copy; the decoded frame is left untouched).
gray: Inputs image. Outputs gray.
Seed 001 blurs with a 9x9 Gaussian of sigma 1 before Canny.
"""

from __future__ import annotations

from typing import Literal

import cv2
from pydantic import Field, field_validator

from aerovis.stages.base import FrameContext, Params, Stage, register


class BlurParams(Params):
    kind: Literal["gaussian", "median"] = Field("gaussian", description="filter")
    kernel_px: int = Field(5, ge=1, le=99, description="kernel size, px (odd)")
    sigma: float = Field(0.0, ge=0, description="Gaussian sigma, px (0: from the kernel size)")

    @field_validator("kernel_px")
    @classmethod
    def _odd(cls, value: int) -> int:
        if value % 2 == 0:
            raise ValueError(f"kernel_px must be odd, got {value}")
        return value


@register
class Blur(Stage):
    name = "blur"
    summary = "Gaussian or median blur of the frame."
    Params = BlurParams
    reads = ("image",)
    writes = ("image",)
    concurrent = True

    def process(self, ctx: FrameContext) -> None:
        p: BlurParams = self.params
        if p.kind == "gaussian":
            ctx.image = cv2.GaussianBlur(ctx.image, (p.kernel_px, p.kernel_px), p.sigma)
        else:
            ctx.image = cv2.medianBlur(ctx.image, p.kernel_px)


class GrayParams(Params):
    pass


@register
class Gray(Stage):
    name = "gray"
    summary = "Grayscale copy of the frame."
    Params = GrayParams
    reads = ("image",)
    writes = ("gray",)
    concurrent = True

    def process(self, ctx: FrameContext) -> None:
        ctx.gray = cv2.cvtColor(ctx.image, cv2.COLOR_BGR2GRAY)
