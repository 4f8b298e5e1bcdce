"""`solid_regions`: keep regions that fill their enclosing circle, then the largest of them.

Inputs: contours. Outputs: contours.
A solid obstacle, a plate or a disc, fills a good share of its smallest enclosing circle
(a square 64 %, a 1.4:1 rectangle 55 %, a disc nearly all of it, and motion blur or
compression round it further). What a colour mask also picks up around it rarely does: a
seam of a few pixels along an edge, the one reddish corner of a pink or salmon patch, a few
bricks of a wall lit up after dehazing. `min_circle_fill` drops regions whose area is below
that share of the circle, before `keep` picks the largest of those left, so a fragment that
happens to be larger cannot push the obstacle out.

Under haze the colours were stretched back by `normalize_light`, and with them the noise
and the compression's chroma errors, by 1/t (t the transmission it estimated): a single
brick or a corner of a few pixels then turns as red as the obstacle. The variance of what a
region's pixels say about its colour grows with 1/t², so `haze_area_px` asks a region for
`haze_area_px * (1/t² - 1)` pixels: nothing in a clear frame, 160 px at t = 0.45.
"""

from __future__ import annotations

import math
from typing import Literal

import cv2
from pydantic import Field

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, register


class SolidRegionsParams(Params):
    min_circle_fill: float = Field(
        0.35, ge=0, le=1,
        description="drop regions whose area is below this share of their minimum enclosing "
        "circle's area (a square fills 0.64, a disc about 0.9, a one-pixel seam far less)",
    )
    keep: Literal["largest", "all"] = Field(
        "largest", description="keep the largest region left, or all of them"
    )
    haze_area_px: float = Field(
        0.0, ge=0,
        description="under haze a region needs this x (1/t^2 - 1) px, t the transmission "
        "from normalize_light (dehazing amplifies noise by 1/t); 0: off, px",
    )


def min_area_under_haze(haze_area_px: float, transmission: float | None) -> float:
    """The area a region needs in a frame of this transmission (0 when clear or unknown)."""
    if not haze_area_px or transmission is None or transmission >= 1.0:
        return 0.0
    return haze_area_px * (1.0 / transmission ** 2 - 1.0)


def circle_fill(blob: Blob) -> float:
    """The region's area over the area of its minimum enclosing circle (0 for a point)."""
    _, radius = cv2.minEnclosingCircle(blob.points)
    circle = math.pi * radius * radius
    return blob.area_px / circle if circle > 0 else 0.0


@register
class SolidRegions(Stage):
    name = "solid_regions"
    summary = "Drop regions that fill too little of their enclosing circle; keep the largest."
    Params = SolidRegionsParams
    reads = ("contours",)
    writes = ("contours",)
    concurrent = True

    def slots_read(self) -> tuple[str, ...]:
        return (*self.reads, "transmission") if self.params.haze_area_px else self.reads

    def process(self, ctx: FrameContext) -> None:
        p: SolidRegionsParams = self.params
        least = min_area_under_haze(p.haze_area_px, ctx.transmission)
        kept = [b for b in ctx.contours
                if b.area_px >= least and circle_fill(b) >= p.min_circle_fill]
        if p.keep == "largest" and kept:
            # max() returns the first of equal areas, as `contours` does.
            kept = [max(kept, key=lambda b: b.area_px)]
        ctx.contours = kept
