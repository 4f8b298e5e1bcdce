"""A wall plane seen by a level camera, possibly turned (yawed) against it.

The range sensor gives the distance d along the optical axis. A wall yawed by angle a has
depth Z = d / (1 - x tan a) at normalised image column x = (u - cx) / fx, so one distance is
not enough far from the centre (about 10 % at the edge of a 10-degree view). Outlines are
therefore back-projected onto the plane and measured there.

The yaw can be estimated from windows: a horizontal edge on the wall at normalised height y0
(where it crosses the centre column) appears with slope dv/du = -(v0 - cy) tan(a) / fx, and
vertical edges stay vertical; a camera roll tilts both alike.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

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


@dataclass(frozen=True, slots=True)
class Side:
    """One straight side of a rectangular outline, fitted to the outline along its middle."""

    #: dv/du of a near-horizontal side, du/dv of a near-vertical one.
    slope: float
    mid_u: float
    mid_v: float
    length_px: float
    horizontal: bool


def fitted_sides(outline: np.ndarray, quad: np.ndarray) -> list[Side]:
    """The sides of `quad`, each fitted to the outline points along its middle (corners are
    rounded by morphology and approxPolyDP places vertices off them, which would tilt a
    two-point slope). Sides shorter than 8 px, or fitted to too few points, are left out."""
    points = densify(outline)
    corners = quad.reshape(-1, 2).astype(np.float32)
    sides = []
    for start, end in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        direction = end - start
        length = float(np.hypot(*direction))
        if length < 8:
            continue
        horizontal = abs(direction[0]) >= 2 * abs(direction[1])
        if not horizontal and abs(direction[1]) < 2 * abs(direction[0]):
            continue  # a diagonal: not a side of an upright rectangle
        unit = direction / length
        offset = points - start
        along = offset @ unit / length
        across = np.abs(offset @ np.array([-unit[1], unit[0]]))
        near = points[(along > 0.15) & (along < 0.85) & (across < 4)]
        if len(near) < 0.3 * length:
            continue
        vx, vy, x0, y0 = cv2.fitLine(near, cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        run, rise = (vx, vy) if horizontal else (vy, vx)
        if abs(run) < 1e-6:
            continue
        sides.append(Side(float(rise / run), float(x0), float(y0), length, horizontal))
    return sides


#: A side whose ends stray this far (px) from the fitted wall model is another outline's
#: mistake (a frame found on part of a side, a region that leaked into the wall): left out.
OUTLIER_PX = 2.5


def _side_rows(sides: list[Side], calibration: Calibration
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Design rows (tan yaw, roll), observed slopes and side lengths of the linear model:
    a horizontal side's slope is lever * tan(yaw) + roll, a vertical side's du/dv is -roll
    (turning a level camera about the vertical keeps vertical edges vertical)."""
    cx, cy = calibration.principal_point()
    rows, slopes, lengths = [], [], []
    for side in sides:
        if side.horizontal:
            v_at_centre = side.mid_v - side.slope * (side.mid_u - cx)
            rows.append((-(v_at_centre - cy) / calibration.fx_px, 1.0))
        else:
            rows.append((0.0, -1.0))
        slopes.append(side.slope)
        lengths.append(side.length_px)
    return np.array(rows), np.array(slopes), np.array(lengths)


def _weighted_fit(design: np.ndarray, slopes: np.ndarray, lengths: np.ndarray
                  ) -> np.ndarray | None:
    """(tan yaw, roll) by least squares weighted by the squared side length (a side's
    slope is known to about a pixel over its length); None when the rows cannot separate
    the two."""
    a = design * lengths[:, None]
    normal = a.T @ a
    if np.linalg.cond(normal) > 1e6:
        return None
    return np.linalg.solve(normal, a.T @ (slopes * lengths))


def estimate_yaw_tan(
    shapes: Iterable[tuple[np.ndarray, np.ndarray]], calibration: Calibration
) -> float | None:
    """tan(yaw) from the sides of rectangles on the wall, given as (outline, quad).

    Horizontal sides tilt with their height in the picture by tan(yaw) (the lever), plus a
    camera roll common to all sides, which the vertical sides measure on their own. Every
    pair of sides proposes a (yaw, roll); the one that the most side length agrees with (no
    side's ends more than OUTLIER_PX off) wins, and the sides that agree with it are fitted
    together. One outline gone wrong does not skew the wall. None when the sides cannot
    separate yaw from roll.
    """
    sides = [side for outline, quad in shapes for side in fitted_sides(outline, quad)]
    if len(sides) < 2:
        return None
    design, slopes, lengths = _side_rows(sides, calibration)
    best, support = None, 0.0
    for i in range(len(sides)):
        for j in range(i + 1, len(sides)):
            pair = np.array([i, j])
            candidate = _weighted_fit(design[pair], slopes[pair], lengths[pair])
            if candidate is None:
                continue
            agree = np.abs(design @ candidate - slopes) * lengths <= OUTLIER_PX
            if lengths[agree].sum() > support:
                best, support = agree, float(lengths[agree].sum())
    if best is None:
        return None
    solution = None
    for _ in range(2):  # refit on the sides that agree, then once more on the refit's
        solution = _weighted_fit(design[best], slopes[best], lengths[best])
        if solution is None:
            return None
        agree = np.abs(design @ solution - slopes) * lengths <= OUTLIER_PX
        if agree.sum() < 2:
            break
        best = agree
    assert solution is not None
    yaw_tan = float(solution[0])
    # A wall seen at more than 45 degrees is not measured from one range reading anyway; such
    # an estimate comes from outlines that are not rectangles on the wall.
    return yaw_tan if abs(yaw_tan) <= 1.0 else None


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
