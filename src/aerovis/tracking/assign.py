"""Matching predicted tracks to detections: a cost from overlap and centre distance, solved
as an optimal assignment (scipy's `linear_sum_assignment`), with gates that refuse pairs too
far apart to be the same object."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

#: (cx, cy, w, h) in pixels.
Box = tuple[float, float, float, float]
_FORBIDDEN = 1e6


def iou(a: Box, b: Box) -> float:
    """Intersection over union of two centre-size boxes."""
    ax0, ay0, ax1, ay1 = a[0] - a[2] / 2, a[1] - a[3] / 2, a[0] + a[2] / 2, a[1] + a[3] / 2
    bx0, by0, bx1, by1 = b[0] - b[2] / 2, b[1] - b[3] / 2, b[0] + b[2] / 2, b[1] + b[3] / 2
    iw = min(ax1, bx1) - max(ax0, bx0)
    ih = min(ay1, by1) - max(ay0, by0)
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def pair_cost(predicted: Box, detected: Box, min_iou: float, max_distance_diag: float) -> float:
    """Cost of calling `detected` the same object as `predicted`: 1 - IoU for overlapping
    boxes; 1 + the centre distance in gate units for boxes close enough without overlap;
    forbidden otherwise, and also when the sizes differ by more than a factor of two."""
    area_ratio = (detected[2] * detected[3]) / max(predicted[2] * predicted[3], 1e-9)
    if not 0.25 <= area_ratio <= 4.0:
        return _FORBIDDEN
    overlap = iou(predicted, detected)
    distance = math.hypot(predicted[0] - detected[0], predicted[1] - detected[1])
    gate = max_distance_diag * math.hypot(predicted[2], predicted[3])
    if overlap >= min_iou and overlap > 0:
        return 1.0 - overlap + 0.1 * min(distance / max(gate, 1e-9), 1.0)
    if distance <= gate:
        return 1.0 + distance / max(gate, 1e-9)
    return _FORBIDDEN


def assign(
    predicted: Sequence[Box], detected: Sequence[Box], min_iou: float, max_distance_diag: float
) -> list[tuple[int, int]]:
    """The (track index, detection index) pairs of the cheapest allowed one-to-one matching."""
    if not predicted or not detected:
        return []
    cost = np.array([[pair_cost(p, d, min_iou, max_distance_diag) for d in detected]
                     for p in predicted])
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if cost[r, c] < _FORBIDDEN]
