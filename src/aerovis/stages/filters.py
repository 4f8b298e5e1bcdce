"""`blur` and `gray`: smoothing and grayscale conversion before edge detection.

blur: Inputs image. Outputs image (a smoothed copy; the decoded frame is left untouched).
gray: Inputs image. Outputs gray: luma, or the brightest or darkest of the three colours.
Seed 001 blurs with a 9x9 Gaussian of sigma 1 before Canny. OpenCV blurs 8-bit images with
a fixed-point kernel (8 fractional bits, the same result on every CPU), where taps under about
1/512 round to zero: seed 001's outer taps (0.00013) are such zeros, and a 7x7 kernel gives the
very same pixels for a fifth less work. `blur` finds the smallest kernel that gives the same
pixels as the one asked for (`smallest_equal_gaussian`, once per frame size) and uses that.
"""

from __future__ import annotations

import threading
from typing import Literal

import cv2
import numpy as np
from pydantic import Field, field_validator

from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register

#: Seed of the random image the kernel sizes are compared on.
_PROBE_SEED = 2026


def smallest_equal_gaussian(kernel_px: int, sigma: float, shape: tuple[int, ...]) -> int:
    """The smallest odd kernel size whose Gaussian blur (same sigma) of an 8-bit image of
    `shape` is pixel for pixel the blur with `kernel_px`: the outer taps that OpenCV's
    fixed-point kernel rounds to zero are left out. Compared on random noise, where a kernel
    differing in any tap changes most pixels; with the same integer kernel, OpenCV's
    fixed-point arithmetic gives the same result for every image. With sigma 0 (derived from
    the size) the size is the kernel."""
    if sigma <= 0 or kernel_px < 3:
        return kernel_px
    probe = np.random.default_rng(_PROBE_SEED).integers(0, 256, shape, np.uint8)
    wanted = cv2.GaussianBlur(probe, (kernel_px, kernel_px), sigma)
    smallest = kernel_px
    for size in range(kernel_px - 2, 0, -2):
        if not np.array_equal(cv2.GaussianBlur(probe, (size, size), sigma), wanted):
            break
        smallest = size
    return smallest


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

    def __init__(self, params: BlurParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        #: The Gaussian kernel size used per 8-bit image shape (see smallest_equal_gaussian).
        self._gaussian_px: dict[tuple[int, ...], int] = {}
        self._sizing = threading.Lock()

    def gaussian_px(self, image: np.ndarray) -> int:
        """The kernel size that gives this image the blur asked for, found once per shape
        (workers may ask at once: the lock makes one of them find it)."""
        p: BlurParams = self.params
        if image.dtype != np.uint8:
            return p.kernel_px
        size = self._gaussian_px.get(image.shape)
        if size is None:
            with self._sizing:
                size = self._gaussian_px.get(image.shape)
                if size is None:
                    size = smallest_equal_gaussian(p.kernel_px, p.sigma, image.shape)
                    self._gaussian_px[image.shape] = size
        return size

    def process(self, ctx: FrameContext) -> None:
        p: BlurParams = self.params
        if p.kind == "gaussian":
            size = self.gaussian_px(ctx.image)
            ctx.image = cv2.GaussianBlur(ctx.image, (size, size), p.sigma)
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
