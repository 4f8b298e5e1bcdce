"""Overlap of axis-aligned boxes given as (x, y, w, h): one definition for scoring person
detections, matching detections to truth and associating tracks."""

from __future__ import annotations

#: Top-left corner and size, in pixels.
Box = tuple[float, float, float, float]


def intersection(a: Box, b: Box) -> float:
    """Area the two boxes share (0 when they do not touch)."""
    width = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    height = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    return max(width, 0.0) * max(height, 0.0)


def iou(a: Box, b: Box) -> float:
    """Intersection over union (0 when either box is empty or they do not overlap)."""
    shared = intersection(a, b)
    union = a[2] * a[3] + b[2] * b[3] - shared
    return shared / union if shared > 0 and union > 0 else 0.0


def inside_fraction(box: Box, region: Box) -> float:
    """Share of `box`'s area that lies inside `region` (0 for an empty box)."""
    area = box[2] * box[3]
    return intersection(box, region) / area if area > 0 else 0.0


def from_centre(box: Box) -> Box:
    """(x, y, w, h) of a box given as (centre x, centre y, w, h)."""
    return (box[0] - box[2] / 2, box[1] - box[3] / 2, box[2], box[3])
