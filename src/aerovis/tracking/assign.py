"""Matching predicted tracks to detections: a cost from overlap and centre distance, solved
as an optimal assignment (scipy's `linear_sum_assignment`), with gates that refuse pairs too
far apart to be the same object."""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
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


def pair_cost(predicted: Box, detected: Box, min_iou: float, max_distance_diag: float) -> float:
    """Cost of calling `detected` the same object as `predicted`, lower is likelier:

    - similar sizes that overlap: 1 - IoU (below 1);
    - a detection mostly inside the prediction or containing it (the object partly hidden
      behind something, or merged with a neighbour): 1 to 1.5;
    - similar sizes, no overlap, centres within the gate: 1.5 to 2.5;
    - anything else is forbidden.
    """
    gate = max(max_distance_diag * math.hypot(predicted[2], predicted[3]), 1e-9)
    return _cost(predicted, detected, gate, min_iou)


def _cost(predicted: Box, detected: Box, gate: float, min_iou: float) -> float:
    """`pair_cost` given the prediction's gate (the same for all its pairs). Written out
    with conditional expressions where `pair_cost` reads best with min and max (`b if b > a
    else a` is what max(a, b) returns, without the call): it runs for every candidate pair
    of every frame."""
    px, py, pw, ph = predicted
    qx, qy, qw, qh = detected
    dx, dy = abs(px - qx), abs(py - qy)
    distance = math.hypot(dx, dy)
    apart = (dx > (pw + qw) / 2 + NEST_PAD * pw + 3.0
             or dy > (ph + qh) / 2 + NEST_PAD * ph + 3.0)
    if apart and distance > gate:  # most pairs of a busy frame: decided without the rest
        return _FORBIDDEN
    area_p = pw * ph
    area_ratio = (qw * qh) / (1e-9 if area_p < 1e-9 else area_p)
    similar = SIMILAR_AREA[0] <= area_ratio <= SIMILAR_AREA[1]
    # the IoU of the two boxes, with the arithmetic of `boxes.iou` of their corner forms
    ax, ay, bx, by = px - pw / 2, py - ph / 2, qx - qw / 2, qy - qh / 2
    right_a, right_b, bottom_a, bottom_b = ax + pw, bx + qw, ay + ph, by + qh
    width = ((right_b if right_b < right_a else right_a) - (bx if bx > ax else ax))
    height = ((bottom_b if bottom_b < bottom_a else bottom_a) - (by if by > ay else ay))
    shared = (0.0 if width < 0.0 else width) * (0.0 if height < 0.0 else height)
    union = area_p + qw * qh - shared
    overlap = shared / union if shared > 0 and union > 0 else 0.0
    if similar and overlap > 0 and overlap >= min_iou:
        share = distance / gate
        return 1.0 - overlap + 0.1 * (1.0 if share > 1.0 else share)
    pad_w, pad_h = NEST_PAD * pw + 3.0, NEST_PAD * ph + 3.0
    padded = (px, py, pw + 2 * pad_w, ph + 2 * pad_h)
    nested = max(containment(detected, padded), containment(predicted, detected))
    if nested >= 0.6 and shares_edges(predicted, detected):
        return 1.0 + 0.5 * (1.0 - nested) / 0.4
    if similar and distance <= gate:
        return 1.5 + distance / gate
    return _FORBIDDEN


#: Relative slack of the sweep's reach, so that rounding can never leave out a pair the
#: exact test would keep.
_REACH_SLACK = 1e-9


def allowed_pairs(predicted: Sequence[Box], detected: Sequence[Box], min_iou: float,
                  max_distance_diag: float) -> list[tuple[float, int, int]]:
    """(cost, track index, detection index) of every pair `pair_cost` allows, in no
    particular order.

    Most pairs of a busy frame are far apart. A pair `pair_cost` does not rule out at once
    has its centres closer along x than the larger of the gate and the half widths plus the
    padding; with the detections sorted by x, each track looks only at those within that
    reach (a bisection), and only they get the full cost."""
    centres_x = [d[0] for d in detected]
    order = sorted(range(len(detected)), key=centres_x.__getitem__)
    xs = [centres_x[di] for di in order]
    widest = max([d[2] for d in detected])
    found = []
    for ti, p in enumerate(predicted):
        gate = max(max_distance_diag * math.hypot(p[2], p[3]), 1e-9)
        reach = max((p[2] + widest) / 2 + NEST_PAD * p[2] + 3.0, gate)
        reach += _REACH_SLACK * reach + _REACH_SLACK
        start = bisect_left(xs, p[0] - reach)
        for position in range(start, bisect_right(xs, p[0] + reach, start)):
            di = order[position]
            cost = _cost(p, detected[di], gate, min_iou)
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
