"""`merge_panes`: the panes of one window, split by mullions and transoms, become one region.

Inputs: contours, image. Outputs: contours.
A window's frame may hold two to four panes of glass. When its bars are neither much darker
nor much brighter than the wall, a mask finds each pane as its own region, and a pipeline
reports several small windows where there is one. Two rectangular regions are panes of the
same window when they line up along a shared side (their extents across the gap overlap by
`min_overlap` of the shorter and, with `min_span_share`, of the longer one), the gap between
them is no wider than a bar (`max_gap_fraction` of the larger side of the pair's box), and
the gap is one flat colour along its length, as a bar is and a strip of brick wall between
two windows is not, and differs from the wall around the pair. Where the light changes
across a wall, a strip of it between two windows can differ from the wall all around them
by more than a bar does; with `min_side_contrast_levels` the gap must also differ from the
wall beside the pair in its own rows, which such a strip matches.
Merged panes are replaced by the convex hull of their outlines, which is the glass area with
the bars, or by their minimum-area rectangle where the hull falls short of one (a pane whose
region took its part of the frame beside panes that did not); `frame_edges` then finds the
frame around it.
Groups join when their boxes line up or when one pane of each does (on a turned wall three
merged panes' box overlaps the fourth pane without holding it). With `trim_fraction`, a
region made far from rectangular by a dark brick touching it is opened back to its pane
first; a ragged region inside the box of merged panes (a pane whose sky reflection the mask
missed) joins them, and the window is then their minimum-area rectangle; so do panes
inside the box of a ragged region that the mask made of a window's other panes (together
they fill that box).
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, register
from aerovis.stages.classify import rectangularity
from aerovis.stages.contours import blob_from_contour
from aerovis.stages.frames import opened_rectangle

Box = tuple[int, int, int, int]
#: A region trimmed by `trim_fraction` is taken as its pane when the opening keeps this much
#: of its area and leaves a rectangle this close to one (a pane a dark brick touched).
TRIM_KEPT_AREA, TRIM_RECTANGULARITY = 0.8, 0.95
#: Merged panes whose hull is less rectangular than this are their minimum-area rectangle
#: (the perspective trapezoids of windows on the rendered facades turned up to 10 degrees
#: stay above it, at 0.974 and more; frame_edges reads each side's slope again anyway).
HULL_RECTANGULARITY = 0.97


class MergePanesParams(Params):
    min_rectangularity: float = Field(
        0.8, gt=0, le=1, description="a pane's area / its minimum-area rectangle, at least"
    )
    max_gap_fraction: float = Field(
        0.12, ge=0, le=0.5,
        description="widest gap between panes, as a fraction of the larger side of the box "
        "holding both",
    )
    min_gap_px: float = Field(4, ge=0, description="gaps up to this are always allowed, px")
    min_overlap: float = Field(
        0.8, gt=0, le=1, description="shared extent along the gap / the shorter pane's, at least"
    )
    max_gap_step_levels: float = Field(
        24, gt=0, le=442,
        description="largest colour change across the gap (BGR distance) for a bar, levels",
    )
    min_bar_contrast_levels: float = Field(
        6, ge=0, le=442,
        description="a bar differs from the wall around the pair by at least this (BGR "
        "distance); a strip of that wall between two windows does not",
    )
    min_side_contrast_levels: float | None = Field(
        None, ge=0, le=442,
        description="a bar also differs by this from the wall on either side of the pair in "
        "its own rows (BGR distance), which a strip of wall between two windows matches "
        "where the light changes across the wall (null: not checked)",
    )
    min_span_share: float | None = Field(
        None, gt=0, le=1,
        description="shared extent along the gap / the longer pane's, at least: the panes of "
        "one window span the same frame, where a small window under a wide one lines up with "
        "it only on the small one's side (null: `min_overlap` alone)",
    )
    trim_fraction: float | None = Field(
        None, gt=0, le=0.5,
        description="a region short of rectangular is opened with a square this fraction of "
        "its shorter side first; if that leaves a rectangle of most of its area (a pane a "
        "dark brick or joint touched), the rectangle is the pane (null: never)",
    )
    min_area_px: float | None = Field(
        None, ge=0,
        description="after merging, drop regions of this area or less, px^2 (so `contours` "
        "can keep the small panes of a window until they are merged; null: keep all)",
    )


def _overlap(a0: int, a1: int, b0: int, b1: int) -> float:
    """Length shared by the ranges [a0, a1) and [b0, b1) over the shorter one's length."""
    shared = min(a1, b1) - max(a0, b0)
    return shared / max(1, min(a1 - a0, b1 - b0))


def within(inner: Box, outer: Box) -> bool:
    """Whether box `inner` lies inside box `outer`."""
    return (inner[0] >= outer[0] and inner[1] >= outer[1]
            and inner[0] + inner[2] <= outer[0] + outer[2]
            and inner[1] + inner[3] <= outer[1] + outer[3])


def gap_between(a: Box, b: Box, min_overlap: float) -> tuple[str, int, int, int, int] | None:
    """The strip between two boxes side by side or one above the other, as (axis, gap start,
    gap end, shared start, shared end); None when they do not line up."""
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    if _overlap(ay, ay + ah, by, by + bh) >= min_overlap:
        left, right = (a, b) if ax <= bx else (b, a)
        start, end = left[0] + left[2], right[0]
        return "x", start, end, max(ay, by), min(ay + ah, by + bh)
    if _overlap(ax, ax + aw, bx, bx + bw) >= min_overlap:
        top, bottom = (a, b) if ay <= by else (b, a)
        start, end = top[1] + top[3], bottom[1]
        return "y", start, end, max(ax, bx), min(ax + aw, bx + bw)
    return None


def gap_is_flat(image: np.ndarray, gap: tuple[str, int, int, int, int], limit: float) -> bool:
    """Whether the gap is one colour, as a bar is: across it (each position's median along
    it stays within `limit` of the middle one: not frame, wall and frame again) and along it
    (the median distance from those medians is within a quarter of `limit`, and nearly every
    position's colour is within `limit` of the gap's: not brick)."""
    axis, start, end, low, high = gap
    inner = slice(start + 1, end - 1)  # the panes' anti-aliased edges are not the bar
    along = slice(low + (high - low) // 5, high - (high - low) // 5)
    strip = image[along, inner] if axis == "x" else image[inner, along].transpose(1, 0, 2)
    if strip.shape[0] == 0 or strip.shape[1] < 3:
        return True
    strip = strip.astype(np.float32)
    profile = np.median(strip, axis=0)  # one colour per position across
    middle = profile[len(profile) // 2]
    if float(np.linalg.norm(profile - middle, axis=1).max()) > limit:
        return False
    texture = np.median(np.linalg.norm(strip - profile[None], axis=2))
    if float(texture) > limit / 4:
        return False
    # Nor crossed by a few short breaks along it (the head joints of a course of bricks
    # between two windows): each position's colour across the gap stays within `limit`
    # of the gap's median colour almost everywhere.
    across = np.median(strip, axis=1)
    breaks = np.linalg.norm(across - np.median(across, axis=0), axis=1)
    return float(np.percentile(breaks, 95)) <= limit


def wall_colour(image: np.ndarray, box: Box) -> np.ndarray:
    """Median colour of a thin ring around `box`, far enough out to pass a frame."""
    x, y, w, h = box
    reach = int(0.3 * min(w, h)) + 4
    height, width = image.shape[:2]
    x0, y0 = max(0, x - reach), max(0, y - reach)
    x1, y1 = min(width, x + w + reach), min(height, y + h + reach)
    ring = np.zeros((y1 - y0, x1 - x0), bool)
    ring[:, :] = True
    ring[3:-3, 3:-3] = False
    return np.median(image[y0:y1, x0:x1][ring].astype(np.float32), axis=0)


def wall_beside(image: np.ndarray, gap: tuple[str, int, int, int, int],
                union: Box) -> list[np.ndarray]:
    """Median colour of the wall on either side of the pair in the gap's own rows (columns,
    for a gap between panes one above the other), as far out as `wall_colour` looks. Where
    the light changes across a wall, a strip of it between two windows can differ from the
    ring all around them by more than a bar would, but not from the wall in line with it."""
    axis, _, _, low, high = gap
    x, y, w, h = union
    reach = int(0.3 * min(w, h)) + 4
    along = slice(low + (high - low) // 5, high - (high - low) // 5)
    limit = image.shape[1] if axis == "x" else image.shape[0]
    near, far = (x, x + w) if axis == "x" else (y, y + h)
    samples = []
    for start in (near - reach - 3, far + reach):
        if start < 0 or start + 3 > limit:
            continue  # that side is out of the picture
        band = image[along, start:start + 3] if axis == "x" else image[start:start + 3, along]
        if band.size:
            samples.append(np.median(band.reshape(-1, image.shape[2]).astype(np.float32),
                                     axis=0))
    return samples


def gap_colour(image: np.ndarray, gap: tuple[str, int, int, int, int]) -> np.ndarray:
    """Median colour of the middle of the gap."""
    axis, start, end, low, high = gap
    middle = (start + end) // 2
    along = slice(low + (high - low) // 5, high - (high - low) // 5)
    strip = image[along, middle] if axis == "x" else image[middle, along]
    return np.median(strip.reshape(-1, image.shape[2]).astype(np.float32), axis=0)


def merged(blobs: list[Blob]) -> Blob:
    """One region covering several: the convex hull of their outlines."""
    hull = cv2.convexHull(np.concatenate([b.points for b in blobs]))
    return blob_from_contour(hull)


def window_of(panes: list[Blob]) -> Blob:
    """Merged panes as one window: their convex hull, or their minimum-area rectangle when
    the hull is short of one (a pane whose region took its part of the frame, the darker
    lower half, beside panes that did not: the hull would cut the frame's corners)."""
    hull = merged(panes)
    if rectangularity(hull) >= HULL_RECTANGULARITY:
        return hull
    return rectangle_of(panes, panes[0])


def _fills_box(blobs: list[Blob], share: float) -> bool:
    """Whether the regions cover at least `share` of the box holding them all (panes of one
    window do, bars aside; a hole with a window beside it does not)."""
    _, _, w, h = cv2.boundingRect(np.concatenate([b.points for b in blobs]))
    return sum(b.area_px for b in blobs) >= share * w * h


def rectangle_of(blobs: list[Blob], like: Blob) -> Blob:
    """The minimum-area rectangle of several regions, labelled as `like`: where a ragged
    region (a pane whose sky reflection the mask missed) joins a window, the hull would cut
    a corner off the glass, and the window's own panes and bars make it a rectangle."""
    box = cv2.boxPoints(cv2.minAreaRect(np.concatenate([b.points for b in blobs])))
    rectangle = blob_from_contour(box.astype(np.float32).reshape(-1, 1, 2))
    rectangle.label, rectangle.extra = like.label, like.extra
    return rectangle


@register
class MergePanes(Stage):
    name = "merge_panes"
    summary = "Merge rectangular regions split by a window's mullions or transoms into one."
    Params = MergePanesParams
    reads = ("contours", "image")
    writes = ("contours",)

    def _joinable(self, image: np.ndarray, a: Box, b: Box) -> bool:
        p: MergePanesParams = self.params
        if within(a, b) or within(b, a):
            return True  # a pane inside the box of panes already merged
        gap = gap_between(a, b, p.min_overlap)
        if gap is None:
            return False
        axis, start, end, low, high = gap
        longer = max(a[3], b[3]) if axis == "x" else max(a[2], b[2])
        if p.min_span_share is not None and high - low < p.min_span_share * longer:
            return False
        # The pair's larger side: a bar is a share of the window's size, and the two panes
        # next to one bar of a three-pane window span only two thirds of it across the bar.
        extent = max(max(a[0] + a[2], b[0] + b[2]) - min(a[0], b[0]),
                     max(a[1] + a[3], b[1] + b[3]) - min(a[1], b[1]))
        if end - start < -2 or end - start > max(p.min_gap_px, p.max_gap_fraction * extent):
            return False
        if end - start <= p.min_gap_px:
            return True
        if not gap_is_flat(image, gap, p.max_gap_step_levels):
            return False
        union = cv2.boundingRect(np.array([a[:2], (a[0] + a[2], a[1] + a[3]), b[:2],
                                           (b[0] + b[2], b[1] + b[3])], np.int32))
        bar = gap_colour(image, gap)
        if float(np.linalg.norm(bar - wall_colour(image, union))) < p.min_bar_contrast_levels:
            return False
        if p.min_side_contrast_levels is None:
            return True
        return all(float(np.linalg.norm(bar - wall)) >= p.min_side_contrast_levels
                   for wall in wall_beside(image, gap, union))

    def _pane_of(self, blob: Blob) -> Blob:
        """The region, or the rectangle left when a dark brick or joint that touched it is
        opened away (`trim_fraction`)."""
        p: MergePanesParams = self.params
        if p.trim_fraction is None or rectangularity(blob) >= p.min_rectangularity:
            return blob
        return opened_rectangle(blob, p.trim_fraction, TRIM_KEPT_AREA, TRIM_RECTANGULARITY) or blob

    def _groups_joinable(self, image: np.ndarray, first: list[Blob],
                         second: list[Blob]) -> bool:
        """Whether two groups of panes are one window: their boxes line up across a bar (the
        upper pane above two lower ones already merged), or one pane of each does (on a
        turned wall the box of three merged panes overlaps the fourth pane's, which lies
        beside and above them, without holding it)."""
        a = cv2.boundingRect(np.concatenate([b.points for b in first]))
        b = cv2.boundingRect(np.concatenate([b.points for b in second]))
        if self._joinable(image, a, b):
            return True
        if len(first) == 1 and len(second) == 1:
            return False  # the boxes were the panes'
        return any(self._joinable(image, pane_a.bbox, pane_b.bbox)
                   for pane_a in first for pane_b in second)

    def process(self, ctx: FrameContext) -> None:
        p: MergePanesParams = self.params
        contours = [self._pane_of(b) for b in ctx.contours]
        panes = [b for b in contours if rectangularity(b) >= p.min_rectangularity]
        others = [b for b in contours if rectangularity(b) < p.min_rectangularity]
        groups = [[b] for b in panes]
        changed = True
        while changed:  # merge until stable: two lower panes first, then the one above them
            changed = False
            for i in range(len(groups)):
                for j in range(i + 1, len(groups)):
                    if self._groups_joinable(ctx.image, groups[i], groups[j]):
                        groups[i] += groups.pop(j)
                        changed = True
                        break
                if changed:
                    break
        # Each group takes the place of its first pane; the other panes leave the list.
        result = {id(g[0]): g[0] if len(g) == 1 else window_of(g) for g in groups}
        # What else lies inside the box of merged panes is glass too: a pane whose reflection
        # of the sky left only a ragged part of it in the mask.
        for group in (g for g in groups if len(g) > 1):
            box = cv2.boundingRect(np.concatenate([b.points for b in group]))
            slack = (box[0] - 2, box[1] - 2, box[2] + 4, box[3] + 4)
            inside = [b for b in others if within(b.bbox, slack)]
            if inside:
                result[id(group[0])] = rectangle_of(group + inside, group[0])
                others = [b for b in others if all(b is not taken for taken in inside)]
        # And the other way round: panes of a window whose other panes the mask already
        # joined into one ragged region (an L of three panes, bars and all) fill its box.
        for region in others:
            slack = (region.bbox[0] - 2, region.bbox[1] - 2, region.bbox[2] + 4,
                     region.bbox[3] + 4)
            inside = [g for g in groups if id(g[0]) in result and within(
                cv2.boundingRect(np.concatenate([b.points for b in g])), slack)]
            window = [region] + [b for g in inside for b in g]
            if inside and _fills_box(window, p.min_rectangularity):
                result[id(region)] = rectangle_of(window, region)
                for group in inside:
                    del result[id(group[0])]
        kept = {id(b) for b in others}
        regions = [result.get(id(b), b) for b in contours if id(b) in kept or id(b) in result]
        if p.min_area_px is not None:
            regions = [b for b in regions if b.area_px > p.min_area_px]
        ctx.contours = regions
