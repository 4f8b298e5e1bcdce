"""`hsv_mask`: pixels inside any of several HSV ranges, OR-ed into one binary mask.

Inputs: image. Outputs: hsv (kept for later stages), mask.
Seed 000 needs two ranges for red, whose hue wraps around 0/179; a range whose lower hue is
above its upper hue is read as wrapping (e.g. [[170, 100, 20], [5, 255, 255]]).
"""

from __future__ import annotations

from typing import Annotated

import cv2
import numpy as np
from pydantic import AfterValidator, Field

from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register

HUE_MAX = 179
SV_MAX = 255


def _check_bound(bound: list[int]) -> list[int]:
    hue, sat, val = bound
    if not 0 <= hue <= HUE_MAX:
        raise ValueError(f"hue must be in 0..{HUE_MAX} (OpenCV halves degrees), got {hue}")
    for channel, value in (("saturation", sat), ("value", val)):
        if not 0 <= value <= SV_MAX:
            raise ValueError(f"{channel} must be in 0..{SV_MAX}, got {value}")
    return bound


def _check_range(pair: list[list[int]]) -> list[list[int]]:
    (_, s_lo, v_lo), (_, s_hi, v_hi) = pair
    if s_lo > s_hi or v_lo > v_hi:
        raise ValueError(
            "lower saturation and value must not exceed the upper ones "
            "(only hue may wrap, lower > upper)"
        )
    return pair


HsvBound = Annotated[list[int], Field(min_length=3, max_length=3), AfterValidator(_check_bound)]
HsvRange = Annotated[
    list[HsvBound], Field(min_length=2, max_length=2), AfterValidator(_check_range)
]


class HsvMaskParams(Params):
    ranges: list[HsvRange] = Field(
        min_length=1,
        description="[[H, S, V] lower, [H, S, V] upper] ranges, inclusive, OR-ed together; "
        "H 0..179, S and V 0..255; lower H > upper H wraps through 0",
    )


def split_wrapping(lower: list[int], upper: list[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    """One `inRange` call per contiguous hue span: a wrapping range becomes two."""
    if lower[0] <= upper[0]:
        spans = [(lower, upper)]
    else:
        spans = [(lower, [HUE_MAX, *upper[1:]]), ([0, *lower[1:]], upper)]
    return [(np.array(lo, np.uint8), np.array(hi, np.uint8)) for lo, hi in spans]


@register
class HsvMask(Stage):
    name = "hsv_mask"
    summary = "Binary mask of the pixels inside any of the HSV ranges (OR-ed)."
    Params = HsvMaskParams
    reads = ("image",)
    writes = ("hsv", "mask")
    concurrent = True

    def __init__(self, params: HsvMaskParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._spans = [span for lo, hi in params.ranges for span in split_wrapping(lo, hi)]

    def process(self, ctx: FrameContext) -> None:
        if ctx.hsv is None or ctx.hsv_of is not ctx.image:
            ctx.hsv = cv2.cvtColor(ctx.image, cv2.COLOR_BGR2HSV)
            ctx.hsv_of = ctx.image
        mask: np.ndarray | None = None
        for lower, upper in self._spans:
            part = cv2.inRange(ctx.hsv, lower, upper)
            mask = part if mask is None else cv2.bitwise_or(mask, part, dst=mask)
        ctx.mask = mask
