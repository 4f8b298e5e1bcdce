"""`wall_colour_mask`: pixels that lack the wall's own colour, added to the mask.

Inputs: image, mask (when combining). Outputs: mask.
Glass that reflects sky is as bright as red brick in gray, so a dark mask finds only the
panes that reflect little. Their colour still tells them apart: glass, interiors, white and
grey frames are nearly neutral (or blue), brick is strongly red, and its shades (lighter and
darker bricks, over-burnt ones, haze) keep that colour's direction. The stage reads the
wall's chromaticity (each colour over the sum of the three) as the frame's median, which the
wall dominates, and marks the pixels whose chromaticity reaches less than `max_wall_share` of
the way from neutral towards the wall's. The test is linear in the pixel's colour, so it does
not depend on the exposure. Thin neutral lines (mortar joints) are opened away.

A wall with little colour of its own (grey plaster, concrete, a cast that neutralises it)
offers no such cue: below `min_wall_chroma` the stage leaves the mask as it is. On a painted
wall with a tint (cream, yellow, or any wall under a colour cast) the same test adds hazy
glass and white or grey frames that the dark and bright masks missed.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from pydantic import Field

from aerovis.stages.base import FrameContext, Params, Stage, register

NEUTRAL = np.full(3, 1.0 / 3.0, np.float32)


class WallColourMaskParams(Params):
    max_wall_share: float = Field(
        0.5, gt=0, lt=1,
        description="off the wall's colour: a pixel's chromaticity reaches less than this "
        "share of the way from neutral to the wall's",
    )
    min_wall_chroma: float = Field(
        0.03, ge=0, le=1,
        description="the wall's chromaticity lies at least this far from neutral (distance of "
        "B, G, R over their sum), or the stage changes nothing",
    )
    open_px: int = Field(
        7, ge=1, le=99,
        description="opening of the off-colour pixels, px: removes lines thinner than this "
        "(mortar joints, anti-aliased edges)",
    )
    min_area_px: int = Field(
        200, ge=0,
        description="off-colour regions smaller than this after the opening are dropped, px^2 "
        "(the crossings of joints a colour cast or JPEG's coarse colour widened)",
    )
    combine: Literal["or", "replace"] = Field(
        "or", description="or: add to the mask of the stages before; replace: the mask is this"
    )


#: A wall's chromaticity closer to neutral than this gives no direction to project on.
MIN_DIRECTION = 1e-6


def wall_chromaticity(image: np.ndarray) -> np.ndarray:
    """Median chromaticity (B, G, R over their sum) of every eighth pixel each way: the
    wall's, where the wall covers most of the frame."""
    sample = image[::8, ::8].reshape(-1, 3).astype(np.float32)
    total = sample.sum(axis=1, keepdims=True)
    lit = total[:, 0] > 0
    if not lit.any():
        return NEUTRAL.copy()  # a black frame has no colour to go by
    return np.median(sample[lit] / total[lit], axis=0)


def off_colour(image: np.ndarray, wall: np.ndarray, share: float) -> np.ndarray:
    """Mask (0/255) of the pixels whose chromaticity, projected on the direction from
    neutral to `wall`, reaches less than `share` of the wall's: one linear form of B, G, R
    that is negative exactly there, so the exposure does not matter."""
    towards = wall - NEUTRAL
    weights = towards / float(towards @ towards)
    # (c - neutral) . weights < share with c = bgr / sum  <=>  bgr . (weights - k) < 0
    k = share + float(NEUTRAL @ weights)
    form = (weights - k).reshape(1, 3).astype(np.float32)
    value = cv2.transform(image.astype(np.float32), form)
    return cv2.threshold(value, 0.0, 255, cv2.THRESH_BINARY_INV)[1].astype(np.uint8)


def without_small(mask: np.ndarray, min_area_px: int) -> np.ndarray:
    """The mask without its connected regions of fewer than `min_area_px` pixels."""
    _, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    keep = (stats[:, cv2.CC_STAT_AREA] >= min_area_px).astype(np.uint8) * 255
    keep[0] = 0
    return keep[labels]


@register
class WallColourMask(Stage):
    name = "wall_colour_mask"
    summary = ("Add to the mask the pixels that lack the wall's own colour (glass, grey and "
               "white frames on red brick), at any exposure.")
    Params = WallColourMaskParams
    reads = ("image", "mask")
    writes = ("mask",)
    concurrent = True

    def slots_read(self) -> tuple[str, ...]:
        p: WallColourMaskParams = self.params
        return ("image", "mask") if p.combine == "or" else ("image",)

    def process(self, ctx: FrameContext) -> None:
        p: WallColourMaskParams = self.params
        image = ctx.image
        previous = ctx.mask if p.combine == "or" else None
        empty = np.zeros(image.shape[:2], np.uint8) if previous is None else previous
        if image.ndim != 3:
            ctx.mask = empty  # a grayscale source has no colour to tell glass by
            return
        wall = wall_chromaticity(image)
        # (With min_wall_chroma 0 an exactly neutral wall still has no direction to go by.)
        if float(np.linalg.norm(wall - NEUTRAL)) < max(p.min_wall_chroma, MIN_DIRECTION):
            ctx.mask = empty
            return
        found = off_colour(image, wall, p.max_wall_share)
        if p.open_px > 1:
            kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (p.open_px, p.open_px))
            # Outside the picture counts as wall: a joint along its edge is opened away too.
            found = cv2.morphologyEx(found, cv2.MORPH_OPEN, kernel,
                                     borderType=cv2.BORDER_CONSTANT, borderValue=0)
        if p.min_area_px > 0:
            found = without_small(found, p.min_area_px)
        ctx.mask = found if previous is None else cv2.bitwise_or(previous, found)
