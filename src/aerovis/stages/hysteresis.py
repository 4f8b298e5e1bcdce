"""`hsv_hysteresis`: colour regions grown from strong pixels into weaker ones.

Inputs: image. Outputs: hsv (kept for later stages), mask.
One HSV band forces a choice: tight enough to refuse orange and skin, it loses an obstacle's
shaded, blurred or noisy edge; loose enough to keep that edge, it takes in the clutter. Here
a pixel inside the `strong` ranges starts a region, and the region takes every connected
pixel inside the looser `weak` ranges (Canny's hysteresis, on colour). A region with fewer
than `min_strong_px` strong pixels, or whose strong pixels are less than `min_strong_share`
of it, is dropped: a patch of brick, wood or skin with a few noisy red pixels is mostly weak,
an obstacle mostly strong, at any distance. `max_grow_px` bounds how far a region grows
from its strong pixels: a blurred or shaded edge is a few pixels wide, and an obstacle on a
brown floor must not take the floor in.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register
from aerovis.stages.color import HsvRange, split_wrapping

Span = tuple[np.ndarray, np.ndarray]


class HsvHysteresisParams(Params):
    strong: list[HsvRange] = Field(
        min_length=1,
        description="[[H, S, V] lower, [H, S, V] upper] ranges that start a region (OR-ed); "
        "H 0..179, lower H > upper H wraps through 0",
    )
    weak: list[HsvRange] = Field(
        min_length=1, description="looser ranges a region grows into from its strong pixels"
    )
    min_strong_px: int = Field(
        1, ge=1, description="a region needs at least this many strong pixels, px"
    )
    max_grow_px: int | None = Field(
        None, ge=1, le=64,
        description="weak pixels join only within this distance of a strong one, px "
        "(null: no limit)",
    )
    min_strong_share: float = Field(
        0.0, ge=0, le=1, description="a region needs at least this share of strong pixels"
    )


def ranges_mask(hsv: np.ndarray, spans: list[Span]) -> np.ndarray:
    """The pixels inside any of the spans (binary, 0 or 255)."""
    mask = cv2.inRange(hsv, spans[0][0], spans[0][1])
    for lower, upper in spans[1:]:
        cv2.bitwise_or(mask, cv2.inRange(hsv, lower, upper), dst=mask)
    return mask


def grow_regions(strong: np.ndarray, weak: np.ndarray, min_strong_px: int,
                 min_strong_share: float = 0.0, max_grow_px: int | None = None) -> np.ndarray:
    """The 8-connected regions of `weak | strong` holding at least `min_strong_px` strong
    pixels and at least `min_strong_share` of strong pixels; with `max_grow_px`, only weak
    pixels that close to a strong one count."""
    if not cv2.countNonZero(strong):
        return np.zeros_like(strong)
    if max_grow_px is not None:
        size = 2 * max_grow_px + 1
        reach = cv2.dilate(strong, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))
        weak = cv2.bitwise_and(weak, reach)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        cv2.bitwise_or(weak, strong), connectivity=8)
    strong_per_label = np.bincount(labels[strong > 0], minlength=count)
    wanted = (strong_per_label >= min_strong_px) & (
        strong_per_label >= min_strong_share * stats[:, cv2.CC_STAT_AREA])
    keep = np.where(wanted, 255, 0).astype(np.uint8)
    keep[0] = 0
    return keep[labels]


@register
class HsvHysteresis(Stage):
    name = "hsv_hysteresis"
    summary = "Colour mask grown from pixels in strong HSV ranges into connected weak ones."
    Params = HsvHysteresisParams
    reads = ("image",)
    writes = ("hsv", "mask")

    def __init__(self, params: HsvHysteresisParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._strong = [s for lo, hi in params.strong for s in split_wrapping(lo, hi)]
        self._weak = [s for lo, hi in params.weak for s in split_wrapping(lo, hi)]

    def process(self, ctx: FrameContext) -> None:
        if ctx.hsv is None or ctx.hsv_of is not ctx.image:
            ctx.hsv = cv2.cvtColor(ctx.image, cv2.COLOR_BGR2HSV)
            ctx.hsv_of = ctx.image
        strong = ranges_mask(ctx.hsv, self._strong)
        weak = ranges_mask(ctx.hsv, self._weak)
        p: HsvHysteresisParams = self.params
        ctx.mask = grow_regions(strong, weak, p.min_strong_px, p.min_strong_share,
                                p.max_grow_px)
