"""A wall plane seen by a level camera, possibly turned (yawed) against it.

The range sensor gives the distance d along the optical axis. A wall yawed by angle a has
depth Z = d / (1 - x tan a) at normalised image column x = (u - cx) / fx, so one distance is
not enough far from the centre (about 10 % at the edge of a 10-degree view). Outlines are
therefore back-projected onto the plane and measured there.

The yaw can be estimated from windows: a horizontal edge on the wall at normalised height y0
(where it crosses the centre column) appears with slope dv/du = -(v0 - cy) tan(a) / fx.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import cv2
import numpy as np

from aerovis.calibration import Calibration


def densify(outline: np.ndarray) -> np.ndarray:
    """Every pixel step along a closed outline (CHAIN_APPROX_SIMPLE keeps only the corners of
    straight runs, too few points to fit a side's slope)."""
    points = outline.reshape(-1, 2).astype(np.float32)
    following = np.roll(points, -1, axis=0)
    pieces = []
    for start, end in zip(points, following, strict=True):
        steps = max(1, int(np.abs(end - start).max()))
        fractions = np.arange(steps, dtype=np.float32)[:, None] / steps
        pieces.append(start + fractions * (end - start))
    return np.concatenate(pieces)


def edge_slopes(outline: np.ndarray, quad: np.ndarray) -> list[tuple[float, float, float, float]]:
    """(slope dv/du, mid u, mid v, length) of each near-horizontal side of `quad`, fitted to the
    outline points along the middle of that side (corners are rounded by morphology and
    approxPolyDP places vertices off them, which would tilt a two-point slope)."""
    points = densify(outline)
    corners = quad.reshape(-1, 2).astype(np.float32)
    sides = []
    for start, end in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        direction = end - start
        length = float(np.hypot(*direction))
        if length < 8 or abs(direction[0]) < 2 * abs(direction[1]):
            continue  # too short, or a vertical side
        unit = direction / length
        offset = points - start
        along = offset @ unit / length
        across = np.abs(offset @ np.array([-unit[1], unit[0]]))
        near = points[(along > 0.15) & (along < 0.85) & (across < 4)]
        if len(near) < 0.3 * length:
            continue
        vx, vy, x0, y0 = cv2.fitLine(near, cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        if abs(vx) < 1e-6:
            continue
        sides.append((float(vy / vx), float(x0), float(y0), length))
    return sides


def estimate_yaw_tan(
    shapes: Iterable[tuple[np.ndarray, np.ndarray]], calibration: Calibration
) -> float | None:
    """tan(yaw) from the horizontal sides of rectangles on the wall, given as (outline, quad).

    Each side's slope is modelled as lever * tan(yaw) + roll, where lever = -(v0 - cy) / fx
    and roll is a slope common to all sides (camera roll, or a tilt of the outlines);
    weighted least squares by side length. None when the sides cannot separate the two.
    """
    cx, cy = calibration.principal_point()
    rows, slopes, weights = [], [], []
    for outline, quad in shapes:
        for slope, mid_u, mid_v, length in edge_slopes(outline, quad):
            v_at_centre = mid_v - slope * (mid_u - cx)
            rows.append((-(v_at_centre - cy) / calibration.fx_px, 1.0))
            slopes.append(slope)
            weights.append(length)
    if len(rows) < 2:
        return None
    design = np.array(rows) * np.sqrt(np.array(weights))[:, None]
    target = np.array(slopes) * np.sqrt(np.array(weights))
    normal = design.T @ design
    if np.linalg.cond(normal) > 1e6:
        return None
    yaw_tan, _roll = np.linalg.solve(normal, design.T @ target)
    # A wall seen at more than 45 degrees is not measured from one range reading anyway; such
    # an estimate comes from outlines that are not rectangles on the wall.
    return float(yaw_tan) if abs(yaw_tan) <= 1.0 else None


def to_wall(points_px: np.ndarray, calibration: Calibration, distance_m: float,
            yaw_tan: float) -> np.ndarray:
    """Pixel points (N x 2) to metres on the wall plane (horizontal along the wall, vertical)."""
    cx, cy = calibration.principal_point()
    pts = points_px.reshape(-1, 2).astype(float)
    x = (pts[:, 0] - cx) / calibration.fx_px
    y = (pts[:, 1] - cy) / calibration.fy_px
    depth = distance_m / np.clip(1 - x * yaw_tan, 1e-3, None)
    along = (x * depth + yaw_tan * (depth - distance_m)) / math.sqrt(1 + yaw_tan**2)
    return np.column_stack([along, y * depth])


def polygon_area(points: np.ndarray) -> float:
    """Shoelace area of a closed polygon given as N x 2 points."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
