"""Match one frame's detections to its truth objects of the same label, one to one.

`iou`: a pair needs an intersection over union of the boxes of at least the threshold; the
best-overlapping pairs are taken first. `center`: a pair needs the detection's centre inside
the truth box; the closest centres are taken first. Greedy in that order, ties by position in
the lists, so the result is deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from aerovis.boxes import iou
from aerovis.evaluation.records import Box

MatchMode = Literal["iou", "center"]
MATCH_MODES: tuple[str, ...] = ("iou", "center")
__all__ = ["MATCH_MODES", "MatchMode", "center_inside", "iou", "match_frame"]


def center_inside(point: tuple[float, float], box: tuple[int, int, int, int]) -> bool:
    x, y, w, h = box
    return x <= point[0] <= x + w and y <= point[1] <= y + h


@dataclass(frozen=True, slots=True)
class FrameMatch:
    """Matched (truth, detection) pairs and what is left on each side."""

    pairs: list[tuple[Box, Box]]
    missed: list[Box]
    false: list[Box]


def match_frame(truth: Sequence[Box], detected: Sequence[Box], mode: MatchMode = "iou",
                min_iou: float = 0.5) -> FrameMatch:
    """Pair the detections of one frame (all of one label) with its truth objects."""
    candidates: list[tuple[float, int, int]] = []
    for ti, t in enumerate(truth):
        for di, d in enumerate(detected):
            if mode == "iou":
                overlap = iou(t.bbox, d.bbox)
                if overlap >= min_iou and overlap > 0:
                    candidates.append((-overlap, ti, di))
            elif center_inside(d.center, t.bbox):
                candidates.append((math.dist(d.center, t.center), ti, di))
    candidates.sort()
    used_t: set[int] = set()
    used_d: set[int] = set()
    pairs: list[tuple[Box, Box]] = []
    for _, ti, di in candidates:
        if ti in used_t or di in used_d:
            continue
        used_t.add(ti)
        used_d.add(di)
        pairs.append((truth[ti], detected[di]))
    missed = [t for i, t in enumerate(truth) if i not in used_t]
    false = [d for i, d in enumerate(detected) if i not in used_d]
    return FrameMatch(pairs, missed, false)
