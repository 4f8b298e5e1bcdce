"""Matching predicted tracks to detections: a cost from overlap and centre distance, solved
as an optimal assignment (scipy's `linear_sum_assignment`), with gates that refuse pairs too
far apart to be the same object."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from aerovis import boxes

#: (cx, cy, w, h) in pixels.
Box = tuple[float, float, float, float]
_FORBIDDEN = 1e6
#: Detected over predicted area for boxes of "similar size".
SIMILAR_AREA = (0.4, 2.5)
#: A partial view may stick out of the predicted box by this share of its size (+ 3 px).
NEST_PAD = 0.1
#: How far (share of the length, + 4 px) a partial view's edge may be from the predicted one.
EDGE_PAD = 0.15


def iou(a: Box, b: Box) -> float:
    """Intersection over union of two centre-size boxes."""
    return boxes.iou(boxes.from_centre(a), boxes.from_centre(b))


def containment(inner: Box, outer: Box) -> float:
    """Share of `inner`'s area that lies inside `outer` (both centre-size boxes)."""
    return boxes.inside_fraction(boxes.from_centre(inner), boxes.from_centre(outer))


def shares_edges(predicted: Box, detected: Box) -> bool:
    """Whether, along each axis, the boxes have about the same length or one edge in common:
    a partial view (an object half behind a pillar, cut by the frame, merged with another)
    keeps at least one of the object's edges; a different, smaller object inside the
    predicted box need not."""
    for axis in (0, 1):
        length_p, length_d = predicted[2 + axis], detected[2 + axis]
        if 0.6 <= length_d / max(length_p, 1e-9) <= 1 / 0.6:
            continue
        tolerance = EDGE_PAD * length_p + 4.0
        low = abs((detected[axis] - length_d / 2) - (predicted[axis] - length_p / 2))
        high = abs((detected[axis] + length_d / 2) - (predicted[axis] + length_p / 2))
        if min(low, high) > tolerance:
            return False
    return True


def _centre_iou(a: Box, b: Box) -> float:
    """`iou` of two centre-size boxes with the arithmetic of `boxes.iou` written out: this
    runs for every candidate pair of every frame."""
    ax, ay, bx, by = a[0] - a[2] / 2, a[1] - a[3] / 2, b[0] - b[2] / 2, b[1] - b[3] / 2
    width = min(ax + a[2], bx + b[2]) - max(ax, bx)
    height = min(ay + a[3], by + b[3]) - max(ay, by)
    shared = max(width, 0.0) * max(height, 0.0)
    union = a[2] * a[3] + b[2] * b[3] - shared
    return shared / union if shared > 0 and union > 0 else 0.0


def pair_cost(predicted: Box, detected: Box, min_iou: float, max_distance_diag: float) -> float:
    """Cost of calling `detected` the same object as `predicted`, lower is likelier:

    - similar sizes that overlap: 1 - IoU (below 1);
    - a detection mostly inside the prediction or containing it (the object partly hidden
      behind something, or merged with a neighbour): 1 to 1.5;
    - similar sizes, no overlap, centres within the gate: 1.5 to 2.5;
    - anything else is forbidden.
    """
    dx, dy = abs(predicted[0] - detected[0]), abs(predicted[1] - detected[1])
    distance = math.hypot(dx, dy)
    gate = max(max_distance_diag * math.hypot(predicted[2], predicted[3]), 1e-9)
    apart = (dx > (predicted[2] + detected[2]) / 2 + NEST_PAD * predicted[2] + 3.0
             or dy > (predicted[3] + detected[3]) / 2 + NEST_PAD * predicted[3] + 3.0)
    if apart and distance > gate:  # most pairs of a busy frame: decided without the rest
        return _FORBIDDEN
    area_ratio = (detected[2] * detected[3]) / max(predicted[2] * predicted[3], 1e-9)
    similar = SIMILAR_AREA[0] <= area_ratio <= SIMILAR_AREA[1]
    overlap = _centre_iou(predicted, detected)
    if similar and overlap > 0 and overlap >= min_iou:
        return 1.0 - overlap + 0.1 * min(distance / gate, 1.0)
    pad_w, pad_h = NEST_PAD * predicted[2] + 3.0, NEST_PAD * predicted[3] + 3.0
    padded = (predicted[0], predicted[1], predicted[2] + 2 * pad_w, predicted[3] + 2 * pad_h)
    nested = max(containment(detected, padded), containment(predicted, detected))
    if nested >= 0.6 and shares_edges(predicted, detected):
        return 1.0 + 0.5 * (1.0 - nested) / 0.4
    if similar and distance <= gate:
        return 1.5 + distance / gate
    return _FORBIDDEN


def allowed_pairs(predicted: Sequence[Box], detected: Sequence[Box], min_iou: float,
                  max_distance_diag: float) -> list[tuple[float, int, int]]:
    """(cost, track index, detection index) of every pair `pair_cost` allows.

    Most pairs of a busy frame are far apart; the test that rules those out (the first of
    `pair_cost`, with the same arithmetic) runs inline here with each track's terms computed
    once, and only the pairs it leaves get the full cost."""
    found = []
    for ti, p in enumerate(predicted):
        px, py, pw, ph = p
        gate = max(max_distance_diag * math.hypot(pw, ph), 1e-9)
        pad_w, pad_h = NEST_PAD * pw, NEST_PAD * ph
        for di, d in enumerate(detected):
            dx, dy = abs(px - d[0]), abs(py - d[1])
            if ((dx > (pw + d[2]) / 2 + pad_w + 3.0 or dy > (ph + d[3]) / 2 + pad_h + 3.0)
                    and math.hypot(dx, dy) > gate):
                continue
            cost = pair_cost(p, d, min_iou, max_distance_diag)
            if cost < _FORBIDDEN:
                found.append((cost, ti, di))
    return found


def assign(
    predicted: Sequence[Box], detected: Sequence[Box], min_iou: float, max_distance_diag: float
) -> list[tuple[int, int]]:
    """The (track index, detection index) pairs of the cheapest allowed one-to-one matching:
    the most allowed pairs, and among those the lowest total cost."""
    if not predicted or not detected:
        return []
    allowed = allowed_pairs(predicted, detected, min_iou, max_distance_diag)
    if not allowed:
        return []
    if len(predicted) == 1 or len(detected) == 1:
        # One track or one detection: the optimal assignment is the single cheapest pair
        # (the default pipeline's one obstacle a frame).
        _, ti, di = min(allowed)
        return [(ti, di)]
    if (len({ti for _, ti, _ in allowed}) == len(allowed)
            and len({di for _, _, di in allowed}) == len(allowed)):
        # No track and no detection in two allowed pairs (objects apart from each other, the
        # usual frame): those pairs are the only optimum, no solver needed.
        return sorted((ti, di) for _, ti, di in allowed)
    # Imported here: scipy.optimize takes a quarter of a second to import, which every
    # `aerovis` command would pay (a live stream's first frames would be missed).
    from scipy.optimize import linear_sum_assignment

    cost = np.full((len(predicted), len(detected)), _FORBIDDEN)
    for value, ti, di in allowed:
        cost[ti, di] = value
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if cost[r, c] < _FORBIDDEN]
