"""`uniform_regions`: drop candidate regions whose surface is textured rather than uniform.

Inputs: contours, image (and transmission with `when: haze`). Outputs: contours.
A painted obstacle is one colour with a little noise on it; a brick wall is a lattice of
pale mortar joints between bricks, wood has its grain. Colour alone cannot always tell them
apart: under haze `normalize_light` stretches every colour back by 1/t, and a deep red
brick comes out as red as the paint. The texture survives dehazing (it is stretched too):
here each region's fine detail, the mean absolute difference between its brightness and a
`box_px` box average of it, over the region's mean brightness, is measured in the region's
core (its outline eroded by `core_px`, so the edge against the background does not count),
and a region above `max_detail` is dropped. With `when: haze` the rule applies only to
frames `normalize_light` found hazy (transmission below 1): in a clear frame colour already
refused the bricks, and a small or noisy obstacle (a dark frame's gain, a far one that is
mostly edge) can carry more detail than a brick lit up by dehazing.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from pydantic import Field

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, register

#: A core smaller than this says too little about the surface: the region is kept.
MIN_CORE_PX = 12


class UniformRegionsParams(Params):
    max_detail: float = Field(
        0.12, gt=0,
        description="drop regions whose fine detail (mean |brightness - box mean| over mean "
        "brightness, in the core) is above this share (paint: about 0.03, mortar and grain "
        "0.1 and up)",
    )
    box_px: int = Field(
        5, ge=3, le=31, description="side of the box the brightness is compared with, px (odd)"
    )
    core_px: int = Field(
        2, ge=0, le=16,
        description="the outline is eroded by this much before measuring, so the region's "
        "edge against the background does not count as detail, px",
    )
    when: Literal["always", "haze"] = Field(
        "always",
        description="apply in every frame, or only in frames normalize_light found hazy "
        "(transmission below 1)",
    )


def surface_detail(image: np.ndarray, blob: Blob, box_px: int, core_px: int) -> float | None:
    """The region's fine detail in its core (see the module), or None when the core is too
    small to tell."""
    x, y, w, h = blob.bbox
    margin = box_px // 2 + 1
    x0, y0 = max(0, x - margin), max(0, y - margin)
    x1, y1 = min(image.shape[1], x + w + margin), min(image.shape[0], y + h + margin)
    region = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.drawContours(region, [blob.points], -1, 255, cv2.FILLED, offset=(-x0, -y0))
    if core_px:
        size = 2 * core_px + 1
        region = cv2.erode(region, cv2.getStructuringElement(cv2.MORPH_RECT, (size, size)))
    core = region > 0
    if np.count_nonzero(core) < MIN_CORE_PX:
        return None
    patch = cv2.cvtColor(image[y0:y1, x0:x1], cv2.COLOR_BGR2GRAY).astype(np.float32)
    detail = cv2.absdiff(patch, cv2.blur(patch, (box_px, box_px)))
    mean = float(patch[core].mean())
    return float(detail[core].mean()) / max(mean, 1.0)


@register
class UniformRegions(Stage):
    name = "uniform_regions"
    summary = "Drop regions whose surface is textured (mortar, grain), not uniform paint."
    Params = UniformRegionsParams
    reads = ("contours", "image")
    writes = ("contours",)
    concurrent = True

    def slots_read(self) -> tuple[str, ...]:
        return (*self.reads, "transmission") if self.params.when == "haze" else self.reads

    def process(self, ctx: FrameContext) -> None:
        p: UniformRegionsParams = self.params
        if not ctx.contours:
            return
        if p.when == "haze" and (ctx.transmission is None or ctx.transmission >= 1.0):
            return
        kept = []
        for blob in ctx.contours:
            detail = surface_detail(ctx.image, blob, p.box_px | 1, p.core_px)
            if detail is None or detail <= p.max_detail:
                kept.append(blob)
        ctx.contours = kept
