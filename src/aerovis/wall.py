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


def _pair_solutions(design: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """(tan yaw, roll) solved exactly from every pair of rows that separates the two (k x 2)."""
    i, j = np.triu_indices(len(design), k=1)
    a, b = design[i], design[j]
    det = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    ok = np.abs(det) > 1e-9
    a, b, det = a[ok], b[ok], det[ok]
    si, sj = slopes[i][ok], slopes[j][ok]
    yaw = (si * b[:, 1] - sj * a[:, 1]) / det
    roll = (a[:, 0] * sj - b[:, 0] * si) / det
    return np.column_stack([yaw, roll])


#: At most this many of the longest sides or lines go into the pairwise search.
MAX_SIDES = 48
#: A level camera is likelier than a rolled one: the search counts a vertical side this long
#: with no tilt, so two sheared sides of one bad outline cannot outvote the rest with a
#: large roll; a camera really rolled is outvoted by its own sides.
LEVEL_PRIOR_PX = 150.0


def yaw_from_sides(sides: list[Side], calibration: Calibration) -> float | None:
    """tan(yaw) from straight sides and lines that are horizontal or vertical on the wall.

    Horizontal ones tilt with their height in the picture by tan(yaw) (the lever), plus a
    camera roll common to all, which the vertical ones measure on their own. Every pair
    proposes a (yaw, roll); the one that the most length agrees with (no side's ends more
    than OUTLIER_PX off) wins, and the sides that agree with it are fitted together, so one
    outline gone wrong does not skew the wall. None when the sides cannot separate yaw
    from roll.
    """
    sides = sorted(sides, key=lambda side: -side.length_px)[:MAX_SIDES]
    if len(sides) < 2:
        return None
    level = Side(0.0, 0.0, 0.0, LEVEL_PRIOR_PX, False)
    design, slopes, lengths = _side_rows([*sides, level], calibration)
    candidates = _pair_solutions(design, slopes)
    if not len(candidates):
        return None
    stray_px = np.abs(candidates @ design.T - slopes[None, :]) * lengths[None, :]
    support = ((stray_px <= OUTLIER_PX) * lengths[None, :]).sum(axis=1)
    best = stray_px[int(np.argmax(support))] <= OUTLIER_PX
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


def estimate_yaw_tan(
    shapes: Iterable[tuple[np.ndarray, np.ndarray]], calibration: Calibration,
    lines: Iterable[Side] = (),
) -> float | None:
    """tan(yaw) from the sides of rectangles on the wall, given as (outline, quad), and any
    straight `lines` of the wall (see yaw_from_sides). An outline whose two vertical sides
    lean apart is no rectangle on the wall (turning the camera keeps both vertical) and is
    left out."""
    sides = []
    for outline, quad in shapes:
        own = fitted_sides(outline, quad)
        upright = [side for side in own if not side.horizontal]
        if len(upright) == 2:
            lean = abs(upright[0].slope - upright[1].slope)
            if lean * min(side.length_px for side in upright) > 2 * OUTLIER_PX:
                continue
        sides += own
    return yaw_from_sides(sides + list(lines), calibration)


#: Fewer long lines than this are things on the wall (a hole's broken side, a sill), not the
#: courses of its texture, and say nothing reliable about the wall's yaw.
MIN_WALL_LINES = 8


def wall_lines(gray: np.ndarray, min_length_px: float) -> list[Side]:
    """Long straight near-horizontal lines in a grayscale picture (brick courses, siding),
    as Sides, or none when there are fewer than MIN_WALL_LINES.

    Found on the picture stretched between its 1st and 99th percentiles (at most 8x, so a
    dark or hazy picture gives the same lines and a plain wall's noise is not blown up),
    from edges whose gradient is mostly vertical (a course's joints, not the head joints
    between bricks, which would only slow the search); short gaps (a head joint, a drain
    pipe) are bridged.
    """
    low, high = (float(v) for v in np.percentile(gray[::4, ::4], (1, 99)))
    scale = min(8.0, 255.0 / max(high - low, 1.0))
    stretched = cv2.GaussianBlur(cv2.convertScaleAbs(gray, alpha=scale, beta=-low * scale),
                                 (5, 5), 0)
    edges = cv2.Canny(stretched, 30, 90)
    across = np.abs(cv2.Sobel(stretched, cv2.CV_16S, 0, 1))
    along = np.abs(cv2.Sobel(stretched, cv2.CV_16S, 1, 0))
    edges[across <= 2 * along] = 0
    found = cv2.HoughLinesP(edges, 1, np.pi / 720, 100, minLineLength=min_length_px,
                            maxLineGap=6)
    if found is None:
        return []
    lines = []
    for x0, y0, x1, y1 in found.reshape(-1, 4).astype(np.float64):
        run, rise = x1 - x0, y1 - y0
        if abs(run) > 5 * abs(rise):
            lines.append(Side(float(rise / run), float((x0 + x1) / 2), float((y0 + y1) / 2),
                              float(np.hypot(run, rise)), True))
    return lines if len(lines) >= MIN_WALL_LINES else []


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
