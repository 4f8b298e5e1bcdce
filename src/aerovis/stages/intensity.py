"""`intensity_mask`: pixels much darker or much brighter than the wall around them.

Inputs: gray. Outputs: mask.
Entry points in a wall are dark openings (glass, interiors) often framed in white or dark
wood. The thresholds follow the frame's own brightness distribution, which the wall
dominates, so the same pipeline works on a pale plaster wall and on red brick: dark is below
`factor` times a low percentile, bright above a high percentile times `factor` plus `offset`
(above the mortar of a brick wall, below a white frame). Factors follow the exposure: a frame
taken at a fifth of the light has every level at a fifth, and the same pixels pass.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field, model_validator

from aerovis.stages.base import FrameContext, Params, Stage, register


class DarkBelow(Params):
    percentile: float = Field(25, ge=0, le=100, description="reference percentile of gray")
    factor: float = Field(0.6, gt=0, le=1, description="dark means below factor x reference")
    weak_factor: float | None = Field(
        None, gt=0, le=1,
        description="also keep pixels below this x reference that touch dark ones (hysteresis)",
    )

    @model_validator(mode="after")
    def _weak_above_strong(self) -> DarkBelow:
        if self.weak_factor is not None and self.weak_factor < self.factor:
            raise ValueError("weak_factor must be >= factor")
        return self


class BrightAbove(Params):
    percentile: float = Field(95, ge=0, le=100, description="reference percentile of gray")
    offset: float = Field(20, ge=0, le=255, description="bright means above reference + offset")
    factor: float = Field(
        1.0, ge=1, le=10,
        description="bright means above factor x reference + offset; a factor follows the "
        "exposure where an offset does not",
    )
    weak_factor: float | None = Field(
        None, ge=1, le=10,
        description="also keep pixels above weak_factor x reference + offset that touch "
        "bright ones (hysteresis)",
    )

    @model_validator(mode="after")
    def _weak_below_strong(self) -> BrightAbove:
        if self.weak_factor is not None and self.weak_factor > self.factor:
            raise ValueError("weak_factor must be <= factor")
        return self


class IntensityMaskParams(Params):
    dark: DarkBelow | None = Field(default_factory=DarkBelow, description="dark threshold")
    bright: BrightAbove | None = Field(None, description="bright threshold (null: off)")

    @model_validator(mode="after")
    def _something(self) -> IntensityMaskParams:
        if self.dark is None and self.bright is None:
            raise ValueError("set `dark`, `bright` or both")
        return self


def grow_into(seeds: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """The connected regions of `candidates` that contain at least one seed pixel."""
    count, labels = cv2.connectedComponents(candidates, connectivity=8)
    keep = np.zeros(count, np.uint8)
    keep[np.unique(labels[seeds > 0])] = 255
    keep[0] = 0
    return keep[labels]


@register
class IntensityMask(Stage):
    name = "intensity_mask"
    summary = "Mask of pixels darker or brighter than the frame's own brightness percentiles."
    Params = IntensityMaskParams
    reads = ("gray",)
    writes = ("mask",)

    def process(self, ctx: FrameContext) -> None:
        p: IntensityMaskParams = self.params
        gray = ctx.gray
        wanted = [q for q in (p.dark and p.dark.percentile, p.bright and p.bright.percentile)
                  if q is not None]
        # A quarter-resolution sample is plenty for percentiles and 16x cheaper.
        levels = dict(zip(wanted, np.percentile(gray[::4, ::4], wanted), strict=True))
        mask = np.zeros_like(gray)
        if p.dark is not None:
            reference = levels[p.dark.percentile]
            strong = cv2.threshold(gray, reference * p.dark.factor, 255, cv2.THRESH_BINARY_INV)[1]
            if p.dark.weak_factor is not None:
                weak = cv2.threshold(gray, reference * p.dark.weak_factor, 255,
                                     cv2.THRESH_BINARY_INV)[1]
                strong = grow_into(strong, weak)
            mask |= strong
        if p.bright is not None:
            reference = levels[p.bright.percentile]
            limit = min(254.0, reference * p.bright.factor + p.bright.offset)
            strong = cv2.threshold(gray, limit, 255, cv2.THRESH_BINARY)[1]
            if p.bright.weak_factor is not None:
                weak_limit = min(254.0, reference * p.bright.weak_factor + p.bright.offset)
                strong = grow_into(strong, cv2.threshold(gray, weak_limit, 255,
                                                         cv2.THRESH_BINARY)[1])
            mask |= strong
        ctx.mask = mask
