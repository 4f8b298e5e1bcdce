"""`hole_rims`: grow a hole's dark region over the broken sides seen around it.

Inputs: contours, image. Outputs: contours.
A hole in a thick wall shows its dark room through the far opening and, around it, the
broken sides of the tunnel, lit from above. The lit sides are about as bright as the wall
(brick in particular), so a darkness mask stops at the room and the hole is measured 5-20 %
small. The sides are smooth patches without the wall's joints: split the picture around a
ragged region into patches bounded by edges (a step between neighbours of more than
`edge_fraction` of the contrast between wall and region) and add each patch that lies within
reach of the region, is not part of the wall that runs beyond that reach (plaster, the grid
of joints), and shares a good part of its border with the region (a brick touching the hole
shares a little, a side strip wrapped around the room shares much of it; specks inside a
patch are not its border). With `spur_fraction`, a spur the mask ran along a mortar joint is
opened off the region first. Rectangular regions (windows) are left alone.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, register
from aerovis.stages.classify import rectangularity
from aerovis.stages.contours import blob_from_contour

_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


class HoleRimsParams(Params):
    max_rectangularity: float = Field(
        0.85, gt=0, le=1,
        description="only regions less rectangular than this (holes, not windows) are grown",
    )
    reach_fraction: float = Field(
        0.25, gt=0, le=1,
        description="patches lie within this fraction of the region's box diagonal of it",
    )
    edge_fraction: float = Field(
        0.055, gt=0, le=1,
        description="an edge is a 3x3 step of more than this fraction of the contrast "
        "between the wall's median gray level and the region's (relative, so a dark or hazy "
        "exposure is read like a clear one)",
    )
    min_shared_fraction: float = Field(
        0.3, gt=0, le=1,
        description="a patch joins when at least this share of its border touches the region",
    )
    min_patch_px: int = Field(
        20, ge=1, description="smaller patches (texture grains) are left out, px"
    )
    spur_fraction: float | None = Field(
        None, gt=0, le=0.2,
        description="first open the region with a kernel this fraction of its box's shorter "
        "side, to cut off a mortar joint the mask ran along, so the bricks beside it are not "
        "taken as sides (null: never)",
    )
    min_spur_kept: float = Field(
        0.9, gt=0, le=1,
        description="... unless that keeps less than this share of the region's area",
    )
    open_px: int = Field(
        5, ge=1, le=64, description="open the smooth pixels with this square kernel first, px, to "
        "cut narrow joins where a side's edge with a brick is faint (1: no opening)",
    )


def filled_outline(patch: np.ndarray) -> np.ndarray:
    """The patch with its holes filled: specks of noise or grit inside a smooth side are
    not its border with anything, and would count against the share it has with the hole."""
    outlines, _ = cv2.findContours(patch, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    whole = np.zeros_like(patch)
    cv2.drawContours(whole, outlines, -1, 1, cv2.FILLED)
    return whole


def largest_piece(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected piece of a 0/1 mask."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 2:
        return mask
    return (labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))).astype(np.uint8)


def rim_patches(gray: np.ndarray, region: np.ndarray, reach_px: int,
                p: HoleRimsParams) -> np.ndarray:
    """Mask of the smooth patches around `region` (uint8 masks of one crop) that join it."""
    outside = region == 0
    # Within reach: a Euclidean distance transform costs the same at any reach, where a
    # dilation by a disc of that radius grows with its area (seconds for a frame-sized hole).
    near = cv2.distanceTransform(outside.astype(np.uint8), cv2.DIST_L2,
                                 cv2.DIST_MASK_PRECISE) <= reach_px
    wall = outside & ~near
    wall_level = float(np.median(gray[wall] if wall.any() else gray[outside]))
    contrast = abs(wall_level - float(np.median(gray[region > 0])))
    step = cv2.morphologyEx(gray, cv2.MORPH_GRADIENT, _CROSS)
    flat = ((step <= p.edge_fraction * max(contrast, 1.0)) & outside).astype(np.uint8)
    if p.open_px > 1:
        flat = cv2.morphologyEx(flat, cv2.MORPH_OPEN, np.ones((p.open_px, p.open_px), np.uint8))
    _, labels, stats, _ = cv2.connectedComponentsWithStats(flat, connectivity=4)
    # A patch reaching beyond the reach is wall (plaster or the grid of joints).
    beyond = set(np.unique(labels[wall]).tolist())
    touching = cv2.dilate(region, _CROSS, iterations=2 + p.open_px // 2) > 0
    # Only patches that touch the region's neighbourhood can share border with it: the many
    # brick faces further out are never looked at, and each patch only inside its own box.
    candidates = set(np.unique(labels[touching]).tolist()) - beyond - {0}
    height, width = labels.shape
    grown = np.zeros_like(region)
    for label in sorted(candidates):
        x, y, w, h, size = (int(v) for v in stats[label])
        if size < p.min_patch_px:
            continue
        x0, y0, x1, y1 = max(0, x - 1), max(0, y - 1), min(width, x + w + 1), min(height, y + h + 1)
        patch = filled_outline((labels[y0:y1, x0:x1] == label).astype(np.uint8))
        border = (patch - cv2.erode(patch, _CROSS)) > 0
        border |= (cv2.dilate(patch, _CROSS) - patch) > 0
        near_region = touching[y0:y1, x0:x1]
        shared = float(np.count_nonzero(border & near_region)) / max(np.count_nonzero(border), 1)
        if shared >= p.min_shared_fraction:
            grown[y0:y1, x0:x1] |= patch
    return grown


@register
class HoleRims(Stage):
    name = "hole_rims"
    summary = "Grow a hole's dark region over the smooth broken sides around it."
    Params = HoleRimsParams
    reads = ("contours", "image")
    writes = ("contours",)

    def _grown(self, gray: np.ndarray, blob: Blob) -> Blob:
        p: HoleRimsParams = self.params
        x, y, w, h = blob.bbox
        reach = max(2, round(p.reach_fraction * float(np.hypot(w, h))))
        pad = 2 * reach + 2
        x0, y0 = max(0, x - pad), max(0, y - pad)
        x1, y1 = min(gray.shape[1], x + w + pad), min(gray.shape[0], y + h + pad)
        crop = gray[y0:y1, x0:x1]
        region = np.zeros(crop.shape, np.uint8)
        cv2.drawContours(region, [blob.points - np.array([x0, y0])], -1, 1, cv2.FILLED)
        cut = False
        if p.spur_fraction is not None:
            side = max(3, round(p.spur_fraction * min(w, h)) | 1)
            opened = cv2.morphologyEx(region, cv2.MORPH_OPEN, cv2.getStructuringElement(
                cv2.MORPH_ELLIPSE, (side, side)))
            kept = np.count_nonzero(opened) / max(np.count_nonzero(region), 1)
            # The opening may leave a spur's thicker end as a piece of its own.
            if kept >= p.min_spur_kept and kept < 1.0:
                region, cut = largest_piece(opened), True
        added = rim_patches(crop, region, reach, p)
        if not added.any() and not cut:
            return blob
        # The edges between patches and region are a pixel or two wide: close them.
        joined = cv2.morphologyEx(region | added, cv2.MORPH_CLOSE, _CROSS, iterations=2)
        contours, _ = cv2.findContours(joined, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        outline = max(contours, key=cv2.contourArea) + np.array([x0, y0])
        grown = blob_from_contour(outline.astype(np.int32))
        grown.label, grown.extra = blob.label, blob.extra
        return grown

    def process(self, ctx: FrameContext) -> None:
        p: HoleRimsParams = self.params
        ragged = [rectangularity(blob) < p.max_rectangularity for blob in ctx.contours]
        if not any(ragged):
            return  # windows only: no gray picture to make
        gray = cv2.cvtColor(ctx.image, cv2.COLOR_BGR2GRAY).astype(np.float32)
        ctx.contours = [self._grown(gray, blob) if is_ragged else blob
                        for blob, is_ragged in zip(ctx.contours, ragged, strict=True)]
