"""`intensity_mask`: pixels much darker or much brighter than the wall around them.

Inputs: gray. Outputs: mask.
Entry points in a wall are dark openings (glass, interiors) often framed in white or dark
wood. The thresholds follow the frame's own brightness distribution, which the wall
dominates, so the same pipeline works on a pale plaster wall and on red brick: dark is below
`factor` times a low percentile, bright above a high percentile times `factor` plus `offset`
(above the mortar of a brick wall, below a white frame). Factors follow the exposure: a frame
taken at a fifth of the light has every level at a fifth, and the same pixels pass.

Haze adds light to every pixel, so glass that reflects a little sky rises above any factor of
the wall's level. `dark.local` keeps such regions all the same when they stand out from the
wall right around them: their median lies well below the ring's, by many times the ring's own
spread (smooth plaster varies by a level or two, bricks and joints by tens, so a dark brick
does not stand out). A region kept that way takes its own threshold, halfway between it and
its wall, so its edge lies where the picture's does.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field, model_validator

from aerovis.stages.base import FrameContext, Params, Stage, register


class LocalContrast(Params):
    ring_px: int = Field(
        12, ge=1, le=200, description="width of the ring around a region read as its wall, px"
    )
    min_spread_ratio: float = Field(
        8.0, gt=0,
        description="the region's median lies at least this many times the ring's spread "
        "(median absolute deviation) below the ring's median",
    )
    min_share: float = Field(
        0.15, gt=0, lt=1,
        description="and at least this share of the ring's median below it",
    )
    min_area_px: int = Field(400, ge=1, description="smaller weak regions are not tried, px^2")


class DarkBelow(Params):
    percentile: float = Field(25, ge=0, le=100, description="reference percentile of gray")
    factor: float = Field(0.6, gt=0, le=1, description="dark means below factor x reference")
    weak_factor: float | None = Field(
        None, gt=0, le=1,
        description="also keep pixels below this x reference that touch dark ones (hysteresis)",
    )
    local: LocalContrast | None = Field(
        None,
        description="also keep weak regions with no dark pixel that stand out from a smooth "
        "wall around them (glass lifted by haze): needs weak_factor (null: off)",
    )

    @model_validator(mode="after")
    def _weak_above_strong(self) -> DarkBelow:
        if self.weak_factor is not None and self.weak_factor < self.factor:
            raise ValueError("weak_factor must be >= factor")
        if self.local is not None and self.weak_factor is None:
            raise ValueError("local needs weak_factor: it looks at the weak regions")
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


def stand_out(gray: np.ndarray, weak: np.ndarray, seeded: np.ndarray,
              p: LocalContrast) -> np.ndarray:
    """The regions of `weak` without a pixel of `seeded` that are much darker than a ring of
    wall around them, relative to how much that wall varies: a window whose glass haze lifted
    above every global threshold still stands out from smooth plaster, and a dark brick does
    not stand out from the bricks and joints around it. The ring leaves out the other weak
    regions, so the middle pane of a window is measured against its bars and frame, not
    against the panes beside it."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(weak, connectivity=8)
    taken = np.zeros(count, bool)
    taken[np.unique(labels[seeded > 0])] = True
    kept = np.zeros_like(weak)
    height, width = gray.shape
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * p.ring_px + 1, 2 * p.ring_px + 1))
    for index in range(1, count):
        x, y, w, h, area = stats[index]
        if taken[index] or area < p.min_area_px:
            continue
        x0, y0 = max(0, x - p.ring_px), max(0, y - p.ring_px)
        x1, y1 = min(width, x + w + p.ring_px), min(height, y + h + p.ring_px)
        region = (labels[y0:y1, x0:x1] == index).astype(np.uint8)
        # The wall is what is around the region but no other candidate: the neighbouring
        # panes of a window lie a bar away and are as dark as this one.
        others = (weak[y0:y1, x0:x1] > 0).astype(np.uint8)
        ring = cv2.dilate(region, kernel) & ~region & ~others & 1
        values = gray[y0:y1, x0:x1]
        wall = values[ring > 0].astype(np.float32)
        if wall.size < p.ring_px:
            continue
        level = float(np.median(wall))
        spread = max(1.0, float(np.median(np.abs(wall - level))))
        inside = float(np.median(values[region > 0]))
        contrast = level - inside
        if contrast >= p.min_spread_ratio * spread and contrast >= p.min_share * level:
            # The region's own threshold, halfway between it and its wall, puts its edge
            # where the picture's is: the weak threshold cut it short inside a blurred edge.
            own = cv2.threshold(values, (level + inside) / 2, 255, cv2.THRESH_BINARY_INV)[1]
            kept[y0:y1, x0:x1] |= grow_into(region * 255, own)
    return kept


@register
class IntensityMask(Stage):
    name = "intensity_mask"
    summary = ("Mask of pixels darker or brighter than the frame's own brightness percentiles "
               "(or, with `local`, regions darker than the smooth wall around them).")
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
                grown = grow_into(strong, weak)
                if p.dark.local is not None:
                    grown |= stand_out(gray, weak, strong, p.dark.local)
                strong = grown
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
