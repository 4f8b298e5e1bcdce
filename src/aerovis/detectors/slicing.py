"""Slices of a frame for small-object detection, and merging what the slices found.

A network shrinks the whole frame to its input: a 30 px person in a 1920x1080 frame becomes
7 px at 416 px, too small to find. Overlapping slices, each shrunk less, keep people large
enough; a whole-frame pass keeps people too large for one slice. A person cut by an interior
slice edge gives a partial box in that slice: the merge joins it with the other passes' boxes
of the same person, or drops it when nothing confirms it, so no half-person is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from aerovis.detectors.decoders import Candidate

#: The height, px at the network input, that slices sized from `min_person_px` bring the
#: smallest wanted person to. YOLOX-Nano, real people shown at known heights at 0.4
#: (benchmarks/person_size.py): 41 % found at 32 px, 69 % at 40, 84 % at 48, 91 % at 64 for
#: upright pedestrians; drone-view people level off near 30 % at any height. Larger targets
#: also make more false persons of small blobs on real drone frames, so person-aerial's rule
#: (best drone recall at precision >= 0.8 with no false person on the pictures without people,
#: benchmarks/person_slicing.py) picks 32; 48 finds more small upright people
#: (benchmarks/README.md) where a few false alarms are acceptable.
PERSON_INPUT_PX = 32
#: A box within this many pixels of an interior slice edge counts as cut by it.
CUT_MARGIN_PX = 3.0

MergeMetric = Literal["iou", "ios"]


@dataclass(frozen=True, slots=True)
class Rect:
    """A region of the frame, and which of its edges lie inside the frame (cut people)."""

    x: int
    y: int
    w: int
    h: int
    interior: tuple[bool, bool, bool, bool] = (False, False, False, False)  # left top right bottom


@dataclass(frozen=True, slots=True)
class Found:
    """A detection of one pass, in frame pixels, and whether a slice edge cut it."""

    candidate: Candidate
    cut: bool


def _starts(length: int, side: int, overlap: float) -> list[int]:
    """Evenly spread starts of windows of `side` covering `length`, overlapping >= overlap."""
    if side >= length:
        return [0]
    step = side * (1 - overlap)
    count = math.ceil((length - side) / step) + 1
    return [round(i * (length - side) / (count - 1)) for i in range(count)]


def sized_slices(width: int, height: int, side_px: int, overlap: float) -> list[Rect]:
    """Square slices of `side_px` (cut to the frame) overlapping by `overlap` of a slice."""
    rects = []
    for y in _starts(height, side_px, overlap):
        for x in _starts(width, side_px, overlap):
            w, h = min(side_px, width - x), min(side_px, height - y)
            rects.append(Rect(x, y, w, h, (x > 0, y > 0, x + w < width, y + h < height)))
    return rects


def grid_slices(width: int, height: int, cols: int, rows: int, overlap: float) -> list[Rect]:
    """`cols` x `rows` slices covering the frame, each overlapping its neighbours by
    `overlap` of its size."""
    tile_w = width / (cols - (cols - 1) * overlap)
    tile_h = height / (rows - (rows - 1) * overlap)
    rects = []
    for row in range(rows):
        for col in range(cols):
            x = round(col * tile_w * (1 - overlap))
            y = round(row * tile_h * (1 - overlap))
            w, h = min(width, round(x + tile_w)) - x, min(height, round(y + tile_h)) - y
            rects.append(Rect(x, y, w, h, (x > 0, y > 0, x + w < width, y + h < height)))
    return rects


def side_for_person(min_person_px: int, input_size: tuple[int, int],
                    person_input_px: int = PERSON_INPUT_PX) -> int:
    """The slice side that brings a `min_person_px` person to `person_input_px` at the input
    (the slice is resized to the input's shorter side)."""
    return max(32, round(min_person_px * min(input_size) / person_input_px))


def is_cut(box: tuple[float, float, float, float], rect: Rect) -> bool:
    """Whether `box` reaches an interior edge of the slice it was found in."""
    x, y, w, h = box
    left, top, right, bottom = rect.interior
    return ((left and x <= rect.x + CUT_MARGIN_PX)
            or (top and y <= rect.y + CUT_MARGIN_PX)
            or (right and x + w >= rect.x + rect.w - CUT_MARGIN_PX)
            or (bottom and y + h >= rect.y + rect.h - CUT_MARGIN_PX))


def overlap(a: tuple[float, ...], b: tuple[float, ...], metric: MergeMetric) -> float:
    """IoU, or intersection over the smaller box (`ios`: a part inside a whole scores 1)."""
    ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = ix * iy
    area_a, area_b = a[2] * a[3], b[2] * b[3]
    if metric == "ios":
        smaller = min(area_a, area_b)
        return inter / smaller if smaller > 0 else 0.0
    union = area_a + area_b - inter
    return inter / union if union > 0 else 0.0


def merge(found: list[Found], metric: MergeMetric, threshold: float) -> list[Candidate]:
    """One candidate per person across passes.

    Boxes of one class overlapping the most confident remaining box by more than
    `threshold` form a group. The group's box is its most confident uncut box; a group of
    cut boxes only is the union of its parts when there are two or more (one person split by
    a slice edge), and is dropped when there is only one (half a person nothing confirms).
    The group keeps its highest confidence.
    """
    merged: list[Candidate] = []
    for class_id in sorted({f.candidate.class_id for f in found}):
        rest = sorted((f for f in found if f.candidate.class_id == class_id),
                      key=lambda f: -f.candidate.confidence)
        while rest:
            head, rest = rest[0], rest[1:]
            joined = [overlap(head.candidate.box, f.candidate.box, metric) > threshold
                      for f in rest]
            group = [head] + [f for f, j in zip(rest, joined, strict=True) if j]
            rest = [f for f, j in zip(rest, joined, strict=True) if not j]
            uncut = [f for f in group if not f.cut]
            confidence = max(f.candidate.confidence for f in group)
            if uncut:
                box = uncut[0].candidate.box
            elif len(group) >= 2:
                box = _union([f.candidate.box for f in group])
            else:
                continue
            merged.append(Candidate(class_id, confidence, box))
    return sorted(merged, key=lambda c: -c.confidence)


def _union(boxes: list[tuple[float, float, float, float]]) -> tuple[float, float, float, float]:
    corners = np.array([(x, y, x + w, y + h) for x, y, w, h in boxes])
    x0, y0 = corners[:, 0].min(), corners[:, 1].min()
    x1, y1 = corners[:, 2].max(), corners[:, 3].max()
    return float(x0), float(y0), float(x1 - x0), float(y1 - y0)
