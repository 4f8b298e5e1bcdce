"""`blur` and `gray`: smoothing and grayscale conversion before edge detection.

blur: Inputs image. Outputs image (a smoothed copy; the decoded frame is left untouched).
gray: Inputs image. Outputs gray: luma, or the brightest or darkest of the three colours.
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
    channel: Literal["luma", "max", "min"] = Field(
        "luma",
        description="luma (the usual weighted sum), max (the brightest of B, G, R: HSV's "
        "value, dark only where every colour is dark, as glass and interiors are and red or "
        "yellow brick is not) or min (bright only where every colour is bright: white)",
    )


@register
class Gray(Stage):
    name = "gray"
    summary = "Grayscale copy of the frame."
    Params = GrayParams
    reads = ("image",)
    writes = ("gray",)
    concurrent = True

    def process(self, ctx: FrameContext) -> None:
        p: GrayParams = self.params
        image = ctx.image
        if p.channel == "luma" or image.ndim == 2:
            ctx.gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
        elif p.channel == "max":
            ctx.gray = cv2.max(cv2.max(image[..., 0], image[..., 1]), image[..., 2])
        else:
            ctx.gray = cv2.min(cv2.min(image[..., 0], image[..., 1]), image[..., 2])
