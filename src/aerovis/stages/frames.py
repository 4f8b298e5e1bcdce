"""`frame_edges`: push a window's outline out from its glass to the outer edge of its frame.

Inputs: contours, image. Outputs: contours.
A mask of dark glass finds the panes; the frame around them is often close to the wall's own
brightness (light grey on plaster, wood on brick), so the region stops at the glass and its
area falls short of the opening by a quarter or more. For each side of every rectangular
region this stage reads a colour profile outward, each position the median along the middle
of the side, and looks for a frame: a flat run of one colour from the glass edge that then
steps to the wall's colour. The side moves to that step, found to a fraction of a pixel.
Steps must be found on two sides and agree in width; a side lit to within a few levels of
the wall then takes a fainter step near that width. A side without a frame (the region
already holds it, or there is none) moves only to its own edge, also to a fraction of a
pixel, and as a line fitted through four stretches of it, so a side keeps the picture's
slope. Regions a little short of rectangular are first opened to cut off what leaked into
them, a dark brick touching a dark frame; with `min_hull_fill`, glass that took only part of
its frame is filled to its hull's rectangle. A region that shows a frame just inside three
of its sides already holds its frame (a colour mask took frame and glass together) and is
not grown: beyond it is wall, whose courses of bricks would pass for a frame; but a side
takes a frame found beyond it that is as wide as the one inside the others and nearer its
colour than the wall's just outside them (the mask took the shaded lower half of a frame,
not the upper). With
`max_leak_fraction`, a ragged region whose mask took bricks or joints along a smooth frame
(a colour cast makes joints and some bricks off the wall's colour) has its sides moved in to
the frame's edge, read from the wall inward. A region that holds its frame but lost notches
of its edge reads that edge farther out where the wall is smooth, as the frame's last step
to the wall (a notch may reach the glass), so a side stays straight.
With `min_bitten_frame_sides`, glass a reflection took a bite out of (too ragged to search)
is taken as its minimum-area rectangle when a frame shows beyond enough of its sides. With
`join_met_frames`, two grown windows whose frames overlap across a side are one window: the
search from each pane crossed the bar they share, which was too like the wall to merge.
"""

from __future__ import annotations

from itertools import combinations

import cv2
import numpy as np
from pydantic import Field

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, register
from aerovis.stages.classify import rectangularity
from aerovis.stages.contours import blob_from_contour
from aerovis.wall import densify

#: The profile reads this far past the widest frame searched, to see the wall itself.
_WALL_PX = 8
#: Offsets of the profile across a region's own edge, for its sub-pixel position.
_ACROSS = np.arange(-3, 4, dtype=np.float32)
#: A frame's edge goes from its colour to the wall's within this many pixels either side.
_EDGE_PX = 2
#: A side's own edge is found in this many stretches along it, for its slope.
_EDGE_SEGMENTS = 4


class FrameEdgesParams(Params):
    min_rectangularity: float = Field(
        0.95, gt=0, le=1, description="regions at least this rectangular get a frame search"
    )
    max_frame_fraction: float = Field(
        0.3, gt=0, le=1,
        description="search this far beyond a side, as a fraction of the region's shorter side",
    )
    min_frame_px: float = Field(3, ge=1, le=256,
                                description="a frame is at least this wide, px")
    min_contrast_levels: float = Field(
        3, gt=0, description="frame and wall colours differ by at least this (BGR distance)"
    )
    trim_fraction: float = Field(
        0.12, ge=0, le=0.5,
        description="open a nearly rectangular region with a kernel this fraction of its "
        "shorter side, to cut off what leaked into it (a dark brick touching a dark frame)",
    )
    min_kept_area: float = Field(
        0.8, gt=0, le=1, description="a trimmed region keeps at least this share of its area"
    )
    max_spread: float = Field(
        0.35, gt=0, le=1,
        description="no point of the frame's run is farther than this x the contrast from it",
    )
    max_texture_ratio: float = Field(
        2.0, gt=0, le=10,
        description="a frame varies along its side at most this x as much as the wall beyond "
        "it (or by min_contrast_levels): a course of bricks is not a frame",
    )
    min_hull_fill: float | None = Field(
        None, gt=0, le=1,
        description="a region that is not rectangular but fills at least this share of a "
        "rectangular convex hull (glass with part of its frame) is taken as that hull's "
        "minimum-area rectangle (null: never)",
    )
    max_leak_fraction: float | None = Field(
        None, gt=0, le=0.5,
        description="a side with no frame beyond it may move inward this far, as a fraction "
        "of the region's shorter side, to the frame's edge when the mask took wall along "
        "the frame (null: never)",
    )
    max_leak_texture_ratio: float = Field(
        0.5, gt=0, le=1,
        description="a frame a side moves inward to varies along it at most this x as much "
        "as the wall beyond: a smooth frame in a rough (brick) wall, where masks leak",
    )
    min_inner_frame_sides: int | None = Field(
        3, ge=2, le=4,
        description="a region that shows a frame just inside this many of its sides already "
        "holds its frame (a mask that found frame and glass together): its sides move only "
        "to their own edges (null: always search outward)",
    )
    min_bitten_frame_sides: int | None = Field(
        None, ge=3, le=4,
        description="a region too ragged for a window that fills `min_bitten_fill` of its "
        "minimum-area rectangle (glass a reflection took a bite out of) is that window when a "
        "frame shows beyond at least this many of the rectangle's sides (null: never)",
    )
    min_bitten_fill: float = Field(
        0.8, gt=0, le=1, description="... the share of that rectangle the region fills"
    )
    join_met_frames: bool = Field(
        True,
        description="join two grown windows whose frames overlap across one side and line "
        "up on the others: the panes of one window, apart across a bar as dark as the wall",
    )
    min_aligned_share: float = Field(
        0.9, gt=0, le=1,
        description="... when their spans along the shared side overlap by at least this "
        "share of the longer one",
    )


def trimmed(blob: Blob, p: FrameEdgesParams) -> Blob | None:
    """The rectangle inside a region with appendages, or None when opening does not leave a
    rectangular region of most of its area (a jagged hole stays as it is)."""
    return opened_rectangle(blob, p.trim_fraction, p.min_kept_area, p.min_rectangularity)


def opened_rectangle(blob: Blob, trim_fraction: float, min_kept_area: float,
                     min_rectangularity: float) -> Blob | None:
    """The region opened with a square `trim_fraction` of its shorter side, when that leaves
    a region of at least `min_rectangularity` and `min_kept_area` of the area (the glass
    without a dark brick or joint that touched it); None otherwise."""
    x, y, w, h = blob.bbox
    size = int(trim_fraction * min(w, h)) | 1
    if size < 3:
        return None
    mask = np.zeros((h + 2, w + 2), np.uint8)
    cv2.drawContours(mask, [blob.points - np.array([x - 1, y - 1], blob.points.dtype)], -1,
                     255, cv2.FILLED)
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (size, size))
    found, _ = cv2.findContours(cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel),
                                cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not found:
        return None
    largest = max(found, key=cv2.contourArea) + np.array([x - 1, y - 1], np.int32)
    candidate = blob_from_contour(largest)
    if candidate.area_px < min_kept_area * blob.area_px:
        return None
    if rectangularity(candidate) < min_rectangularity:
        return None
    candidate.label, candidate.extra = blob.label, blob.extra
    return candidate


def filled(blob: Blob, p: FrameEdgesParams) -> Blob | None:
    """The minimum-area rectangle of a region's convex hull, when the region fills most of
    that hull and the hull is rectangular: glass with the part of its frame a threshold took
    (the frame's lower half, shaded darker), whose notches would make it a hole. None
    otherwise."""
    assert p.min_hull_fill is not None
    hull = blob_from_contour(cv2.convexHull(blob.points))
    if hull.area_px <= 0 or blob.area_px < p.min_hull_fill * hull.area_px:
        return None
    if rectangularity(hull) < p.min_rectangularity:
        return None
    # Its minimum-area rectangle: the hull's own corners cut across the notches, and the
    # sides that are left at the glass then find their frame beyond.
    box = cv2.boxPoints(cv2.minAreaRect(hull.points)).astype(np.float32)
    rectangle = blob_from_contour(box.reshape(-1, 1, 2))
    rectangle.label, rectangle.extra = blob.label, blob.extra
    return rectangle


def quad_of(blob: Blob) -> np.ndarray:
    """Four corners of a rectangular region, where lines fitted to the middle of each side
    meet (corners rounded by morphology would tilt a side drawn corner to corner); from its
    minimum-area rectangle when the outline does not simplify to four sides."""
    hull = cv2.convexHull(blob.points)
    approx = cv2.approxPolyDP(hull, 0.02 * cv2.arcLength(hull, True), True).reshape(-1, 2)
    if len(approx) != 4:
        return cv2.boxPoints(cv2.minAreaRect(blob.points)).astype(np.float32)
    corners = approx.astype(np.float32)
    points = densify(blob.points)
    lines = []
    for i in range(4):
        start, end = corners[i], corners[(i + 1) % 4]
        length = float(np.hypot(*(end - start)))
        unit = (end - start) / max(length, 1e-6)
        offset = points - start
        along = offset @ unit / max(length, 1e-6)
        across = np.abs(offset @ np.array([-unit[1], unit[0]], np.float32))
        near = points[(along > 0.15) & (along < 0.85) & (across < 3)]
        if len(near) < max(4, 0.3 * length):
            lines.append((start, unit))
            continue
        vx, vy, x0, y0 = cv2.fitLine(near, cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        lines.append((np.array([x0, y0], np.float32), np.array([vx, vy], np.float32)))
    return meeting_points(lines, corners)


def meeting_points(lines: list[tuple[np.ndarray, np.ndarray]],
                   fallback: np.ndarray) -> np.ndarray:
    """Corner i where line i-1 meets line i (each a point and a direction); parallel lines
    keep the fallback corner."""
    corners = []
    for i in range(4):
        (p0, d0), (p1, d1) = lines[i - 1], lines[i]
        matrix = np.array([d0, -d1], np.float64).T
        if abs(np.linalg.det(matrix)) < 1e-6:
            corners.append(fallback[i])
            continue
        s, _ = np.linalg.solve(matrix, (p1 - p0).astype(np.float64))
        corners.append(p0 + s * d0)
    return np.array(corners, np.float32)


def side_profile(image: np.ndarray, start: np.ndarray, end: np.ndarray, outward: np.ndarray,
                 offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median colour along the middle 70 % of a side at each offset outward (len x 3), and
    how much the colour varies along the side there (median distance from that median):
    small on a frame, large on brick."""
    length = float(np.hypot(*(end - start)))
    along = np.linspace(0.15, 0.85, max(5, int(0.7 * length)), dtype=np.float32)
    points = start + along[None, :, None] * (end - start) + offsets[:, None, None] * outward
    samples = cv2.remap(image, points[..., 0], points[..., 1], cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE).reshape(len(offsets), len(along), -1)
    profile = np.median(samples, axis=1)
    texture = np.median(np.linalg.norm(samples - profile[:, None, :], axis=2), axis=1)
    return profile, texture


def frame_step(profile: np.ndarray, texture: np.ndarray, p: FrameEdgesParams,
               wall_px: int) -> float | None:
    """Offset index of the frame-to-wall edge in a profile that starts just outside the
    glass and ends with at least `wall_px` of wall, or None when the profile shows no frame.

    The frame's colour is read next to the glass. Its edge is the first place the profile
    leaves that colour for good and at once: the colours after the edge must stay away from
    it (a mortar joint between bricks of the frame's colour does not), and the change must
    happen within a few pixels (a wall's slow shading is no edge). A frame is also one
    colour along its length, which a course of bricks of different shades is not.
    """
    n = len(profile)
    first = max(1, int(np.ceil(p.min_frame_px)))
    if n < first + wall_px:
        return None
    frame = np.median(profile[1:first + 2], axis=0)  # profile[0] may blend with the glass
    distance = np.linalg.norm(profile - frame, axis=1)
    # Leaving the frame: a quarter of the way to the wall's colour (read past the widest
    # frame searched), and never less than min_contrast_levels.
    far = float(np.linalg.norm(np.median(profile[-wall_px:], axis=0) - frame))
    tolerance = max(p.min_contrast_levels, 0.25 * far)
    departed = np.flatnonzero(distance[first:n - wall_px + 1] > tolerance)
    if departed.size == 0:
        return None
    k = first + int(departed[0])
    # A frame whose colour drifts towards the edge (JPEG's blocks, a soft edge) departs a
    # little early: the edge is the steepest change within a few pixels of that point.
    near = np.arange(k, min(k + _EDGE_PX + 1, n - wall_px + 1))
    k = int(near[np.argmax(distance[near + 1] - distance[near - 1])]) if near.size else k
    wall = np.median(profile[k:], axis=0)
    contrast = float(np.linalg.norm(wall - frame))
    if contrast < p.min_contrast_levels:
        return None
    # The run of frame colour, from the first pixel clear of the glass's blur (the second
    # when the frame is wide enough to spare it: a median blur and JPEG smear the edge).
    run = slice(2 if k - _EDGE_PX >= 5 else 1, max(2, k - _EDGE_PX))
    if float(distance[run].max()) > p.max_spread * contrast:
        return None  # the run before the edge is not one flat colour across
    # Nor along the side, nor much rougher than the wall beyond it: bricks between a window
    # and its neighbour's smooth frame are not a frame.
    beyond = texture[k + 1 + _EDGE_PX:k + 5 + _EDGE_PX]
    allowed = p.max_spread * contrast
    if beyond.size:
        allowed = min(allowed, p.max_texture_ratio * float(np.median(beyond)))
    if float(np.median(texture[run])) > max(p.min_contrast_levels, allowed):
        return None
    after = np.median(profile[k:k + 1 + _EDGE_PX], axis=0)
    jump = float(np.linalg.norm(after - frame))
    before = profile[max(0, k - 1 - _EDGE_PX)]
    if float(np.linalg.norm(after - before)) < 0.6 * max(jump, contrast):
        return None  # a slow change, not an edge
    # Sub-pixel: where the profile is halfway from the frame's colour to what follows it.
    share = (profile - frame) @ (after - frame) / max(jump, 1e-6) ** 2
    e = k
    while e > 1 and share[e - 1] >= 0.5:
        e -= 1
    low, high = share[e - 1], share[e]
    fraction = (0.5 - low) / (high - low) if high > low else 0.5
    return e - 1 + float(np.clip(fraction, 0.0, 1.0))


def run_colour(profile: np.ndarray, step: float) -> np.ndarray:
    """The colour of the frame's run in a profile whose frame ends at index `step`."""
    return np.median(profile[1:max(2, int(step) - _EDGE_PX)], axis=0)


def faint_step(profile: np.ndarray, expected: float, min_contrast: float) -> float | None:
    """Where a profile crosses halfway from its colour next to the glass to the wall's, if
    that happens within 40 % of the `expected` index and the two differ by `min_contrast`."""
    low, high = int(np.floor(0.6 * expected)), int(np.ceil(1.4 * expected)) + 1
    if low < 2 or high + _EDGE_PX + 2 > len(profile):
        return None
    frame = np.median(profile[1:low], axis=0)
    wall = np.median(profile[high:high + _EDGE_PX + 4], axis=0)
    contrast = float(np.linalg.norm(wall - frame))
    if contrast < min_contrast:
        return None
    share = (profile - frame) @ (wall - frame) / contrast**2
    for e in range(low, high + 1):
        if share[e - 1] < 0.5 <= share[e]:
            return e - 1 + float((0.5 - share[e - 1]) / (share[e] - share[e - 1]))
    return None


def consistent(steps: list[float | None]) -> list[float | None]:
    """A frame's sides are about equally wide: keep the steps found on at least two sides
    within a factor of two of their median; a lone step (a wall's far edge) is dropped."""
    found = [s for s in steps if s is not None]
    if len(found) < 2:
        return [None] * len(steps)
    middle = float(np.median(found))
    kept = [s if s is not None and middle / 2 <= s <= 2 * middle else None for s in steps]
    # Two steps that disagree leave one: as lone as if it had been found alone.
    return kept if sum(s is not None for s in kept) >= 2 else [None] * len(steps)


def edge_offset(across: np.ndarray, min_contrast: float) -> float:
    """Where a profile read at _ACROSS offsets crosses halfway from the region's colour (its
    first two samples) to the outside's (its last two), as an offset; 0 without contrast."""
    found = edge_crossing(across, min_contrast)
    return 0.0 if found is None else found


def edge_crossing(across: np.ndarray, min_contrast: float,
                  offsets: np.ndarray = _ACROSS) -> float | None:
    """`edge_offset`, or None where there is no contrast or no crossing (`offsets`: where
    the profile was read)."""
    inside, outside = across[:2].mean(axis=0), across[-2:].mean(axis=0)
    contrast = float(np.linalg.norm(outside - inside))
    if contrast < min_contrast:
        return None
    share = (across - inside) @ (outside - inside) / contrast**2
    for i in range(1, len(share)):
        if share[i - 1] < 0.5 <= share[i]:
            fraction = (0.5 - share[i - 1]) / (share[i] - share[i - 1])
            return float(offsets[i - 1] + fraction * (offsets[i] - offsets[i - 1]))
    return None


def outer_crossing(across: np.ndarray, min_contrast: float, offsets: np.ndarray,
                   frame: np.ndarray, wall: np.ndarray) -> float | None:
    """Where a profile steps from the `frame` colour to the `wall`'s for the last time, read
    from the outside inward: halfway across the outermost change within a few pixels of
    at least half the frame's contrast with the wall, as an offset; None without one, or
    when what ends there is nearer the wall's colour than the frame's. Where a region
    holding its frame lost a notch of it, the profile runs from glass through what is left
    of the frame to the wall, and the frame's outer edge is the last step, not the first
    (a wall's slow shading is no step)."""
    w = _EDGE_PX + 1
    least = max(min_contrast, 0.5 * float(np.linalg.norm(frame - wall)))
    jumps = np.array([float(np.linalg.norm(across[i + w] - across[i - w]))
                      for i in range(w, len(across) - w)])
    steep = np.flatnonzero(jumps >= least)
    if steep.size == 0:
        return None
    # The steepest place of the outermost step (which starts at steep[-1]'s foot).
    last = int(steep[-1])
    near = np.arange(max(0, last - 2 * w), last + 1)
    c = w + int(near[np.argmax(jumps[near])])
    before, after = across[c - w], across[c + w]
    if float(np.linalg.norm(before - frame)) >= float(np.linalg.norm(before - wall)):
        return None  # what ends there is wall (a darker course beyond it), not the frame
    jump = after - before
    share = (across - before) @ jump / max(float(jump @ jump), 1e-6)
    for i in range(c - w + 1, c + w + 1):
        if share[i - 1] < 0.5 <= share[i]:
            fraction = (0.5 - share[i - 1]) / (share[i] - share[i - 1])
            return float(offsets[i - 1] + fraction * (offsets[i] - offsets[i - 1]))
    return None


def edge_line(image: np.ndarray, start: np.ndarray, end: np.ndarray, outward: np.ndarray,
              min_contrast: float, across: np.ndarray = _ACROSS,
              frame: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[float, float]:
    """The region's own edge along a side as outward offsets at its start and its end: the
    edge is found in each of _EDGE_SEGMENTS stretches of the side and a line fitted through
    them, so a side a mask left square to the picture takes the slope of the picture's edge
    (a turned wall's window is a trapezoid, and its wall's yaw is read from that slope).
    With fewer stretches found, or a fit that strays, one offset for the whole side.
    With the colours of a `frame` the region holds and of the wall, each stretch's edge is
    that frame's outer edge, its last step of colour (`outer_crossing`)."""
    whole = edge_offset(side_profile(image, start, end, outward, _ACROSS)[0], min_contrast)
    places, offsets = [], []
    for k in range(_EDGE_SEGMENTS):
        t0, t1 = 0.1 + 0.8 * k / _EDGE_SEGMENTS, 0.1 + 0.8 * (k + 1) / _EDGE_SEGMENTS
        a, b = start + t0 * (end - start), start + t1 * (end - start)
        # side_profile reads the middle 70 % of what it is given: widen to cover t0..t1.
        a, b = a - 0.22 * (b - a), b + 0.22 * (b - a)
        profile = side_profile(image, a, b, outward, across)[0]
        found = (edge_crossing(profile, min_contrast, across) if frame is None
                 else outer_crossing(profile, min_contrast, across, *frame))
        if found is not None:
            places.append((t0 + t1) / 2)
            offsets.append(found)
    if len(places) < _EDGE_SEGMENTS - 1:
        return whole, whole
    slope, level = np.polyfit(places, offsets, 1)
    residual = np.abs(np.polyval((slope, level), places) - np.array(offsets))
    if float(residual.max()) > 1.0:
        return whole, whole
    return float(level), float(level + slope)


def inner_edge(image: np.ndarray, start: np.ndarray, end: np.ndarray, outward: np.ndarray,
               reach: int, p: FrameEdgesParams) -> float | None:
    """Where a region that leaked past its window onto the wall really ends, as an inward
    (negative) offset from its side; None when the side is at the picture's edge already.

    A colour mask can take bricks or joints along a frame with the frame, so the region's
    side lies a few pixels out on the wall. Read inward from the wall beyond the side, the
    colour along the side stays the wall's (the median along the side is brick, whatever
    the mask took; a joint across it is passed) until it steps onto the frame: a flat run
    of another colour, at least `min_frame_px` wide and much smoother along the side than
    the wall (`max_leak_texture_ratio`; on a smooth wall a mask does not leak, and a frame
    of nearly the wall's colour must not pass for wall). The side's edge is halfway across
    that step."""
    # The wall is read over two courses' height beyond the side, so a bed joint just
    # outside does not pass for the wall's colour.
    offsets = np.arange(-reach, 2 * _WALL_PX, dtype=np.float32)
    profile, texture = side_profile(image, start, end, outward, offsets)
    outside = offsets >= 3
    wall = np.median(profile[outside], axis=0)
    wall_texture = float(np.median(texture[outside]))
    distance = np.linalg.norm(profile - wall, axis=1)
    band = distance[offsets <= 0]
    if band.size == 0:
        return None
    tolerance = max(3 * p.min_contrast_levels, 0.35 * float(band.max()))
    run = max(2, int(np.ceil(p.min_frame_px)))
    last = int(np.flatnonzero(offsets <= 2)[-1])
    for j in range(last, run - 1, -1):
        inner = slice(j - run, j)  # the run just inside position j
        if distance[j] <= tolerance or not (distance[inner] > tolerance).all():
            continue  # the wall's colour, or a joint across it: walk on inward
        stretch = profile[inner]
        level = float(np.median(distance[inner]))
        if float(np.median(texture[inner])) > p.max_leak_texture_ratio * wall_texture:
            return None  # as rough as the wall: not a frame, or a smooth wall, not brick
        if float(np.linalg.norm(stretch - np.median(stretch, axis=0), axis=1).max()) > \
                p.max_spread * level:
            return None  # not one flat colour: no frame here to end at
        # Halfway from the wall's colour to the frame's, to a fraction of a pixel.
        k = j
        while k > j - run and distance[k] < level / 2:
            k -= 1
        low, high = distance[k + 1], distance[k]
        fraction = (level / 2 - low) / max(high - low, 1e-6)
        edge = float(offsets[k + 1] - np.clip(fraction, 0.0, 1.0))
        return edge if edge < -2 else None
    return None


def grown_quad(quad: np.ndarray, shifts: list[float | tuple[float, float]]) -> np.ndarray:
    """The quad with each side i (corner i to i+1) moved outward by shifts[i] pixels, or by
    shifts[i][0] at its start and shifts[i][1] at its end."""
    centre = quad.mean(axis=0)
    lines = []
    for i, shift in enumerate(shifts):
        at_start, at_end = shift if isinstance(shift, tuple) else (shift, shift)
        start, end = quad[i], quad[(i + 1) % 4]
        direction = (end - start) / np.hypot(*(end - start))
        normal = np.array([direction[1], -direction[0]], np.float32)
        if normal @ ((start + end) / 2 - centre) < 0:
            normal = -normal
        first, last = start + at_start * normal, end + at_end * normal
        lines.append((first, (last - first).astype(np.float32)))
    return meeting_points(lines, quad)


def frames_meet(a: tuple[int, int, int, int], b: tuple[int, int, int, int],
                min_aligned_share: float) -> bool:
    """Whether two boxes overlap across one side by less than half the smaller of them, and
    line up along it: the outer frames of two panes that share a bar."""
    for axis in (0, 1):
        across, along = axis, 1 - axis
        a0, a1 = a[across], a[across] + a[across + 2]
        b0, b1 = b[across], b[across] + b[across + 2]
        shared = min(a1, b1) - max(a0, b0)
        if not 0 < shared < 0.5 * min(a[across + 2], b[across + 2]):
            continue
        c0, c1 = a[along], a[along] + a[along + 2]
        d0, d1 = b[along], b[along] + b[along + 2]
        overlap = min(c1, d1) - max(c0, d0)
        if overlap >= min_aligned_share * max(c1 - c0, d1 - d0):
            return True
    return False


def join_met_frames(regions: list[Blob], grown: list[int],
                    min_aligned_share: float) -> list[Blob]:
    """The regions with each set of grown windows (indices `grown`) whose frames meet
    replaced by the convex hull of the set. Frames are solid, so the frames of two windows
    cannot overlap: when they do, the frame search of each pane crossed the bar they share
    (a bar too close to the wall's colour for `merge_panes` to take it as one window)."""
    groups = [[k] for k in grown]

    def box(group: list[int]) -> tuple[int, int, int, int]:
        x, y, w, h = cv2.boundingRect(np.concatenate([regions[k].points for k in group]))
        return int(x), int(y), int(w), int(h)

    changed = True
    while changed:  # until stable: a third pane meets the two already joined
        changed = False
        for i, j in combinations(range(len(groups)), 2):
            if frames_meet(box(groups[i]), box(groups[j]), min_aligned_share):
                groups[i] += groups.pop(j)
                changed = True
                break
    result: list[Blob | None] = list(regions)
    for group in (g for g in groups if len(g) > 1):
        first = regions[min(group)]
        hull = cv2.convexHull(np.concatenate([regions[k].points for k in group]))
        joined = blob_from_contour(hull)
        joined.label, joined.extra = first.label, first.extra
        for k in group:
            result[k] = None
        result[min(group)] = joined
    return [r for r in result if r is not None]


@register
class FrameEdges(Stage):
    name = "frame_edges"
    summary = "Grow rectangular regions from a window's glass to the outer edge of its frame."
    Params = FrameEdgesParams
    reads = ("contours", "image")
    writes = ("contours",)

    def _inner_frames(self, image: np.ndarray, sides: list[tuple[np.ndarray, np.ndarray,
                                                                    np.ndarray]],
                      offsets: np.ndarray) -> tuple[float, np.ndarray, list[bool]] | None:
        """The width and colour of the frame just inside the region's sides (a flat run from
        the edge inward, then the glass) and which sides show it, or None when it shows
        inside fewer than `min_inner_frame_sides` of them: a region that has them reaches
        its outer frame."""
        p: FrameEdgesParams = self.params
        if p.min_inner_frame_sides is None:
            return None
        profiles = [side_profile(image, start, end, -outward, offsets)
                    for start, end, outward in sides]
        inner = consistent([frame_step(profile, texture, p, _WALL_PX)
                            for profile, texture in profiles])
        found = [(step, profile) for step, (profile, _) in zip(inner, profiles, strict=True)
                 if step is not None]
        if len(found) < p.min_inner_frame_sides:
            return None
        colour = np.median([run_colour(profile, step) for step, profile in found], axis=0)
        width = float(offsets[0]) + float(np.median([s for s, _ in found]))
        return width, colour, [step is not None for step in inner]

    def _missing_side(self, profile: np.ndarray, texture: np.ndarray, frame: np.ndarray,
                      width: float, wall: np.ndarray, start: float) -> float | None:
        """A side of a region that holds its frame on its other sides where the frame lies
        beyond it instead (the mask took the frame of the darker lower panes but not of the
        upper ones): the frame's edge when a frame about as wide as the others (not what is
        left of a frame the region holds most of) shows beyond this side, nearer their
        `frame` colour than the `wall`'s just outside them (not a strip of wall up to the
        next window); else None."""
        p: FrameEdgesParams = self.params
        step = frame_step(profile, texture, p, _WALL_PX)
        if step is None or not 0.75 * width <= start + step <= 1.5 * width:
            return None
        colour = run_colour(profile, step)
        if float(np.linalg.norm(colour - frame)) >= float(np.linalg.norm(colour - wall)):
            return None
        return start + step

    def _outer(self, image: np.ndarray, blob: Blob, ragged: bool = False,
               min_frame_sides: int = 0) -> Blob | None:
        """The region grown to its frame's outer edge; `ragged`: its outline was not
        rectangular before it was trimmed or filled (a mask that leaked onto the wall).
        None when a frame shows beyond fewer than `min_frame_sides` sides."""
        p: FrameEdgesParams = self.params
        quad = quad_of(blob)
        centre = quad.mean(axis=0)
        shorter = min(blob.bbox[2], blob.bbox[3])
        reach = int(np.ceil(p.max_frame_fraction * shorter + p.min_frame_px))
        # From 2: the pixel just outside the outline blends glass and frame.
        offsets = np.arange(2, reach + _WALL_PX, dtype=np.float32)
        directions = []
        for i in range(4):
            start, end = quad[i], quad[(i + 1) % 4]
            direction = (end - start) / max(float(np.hypot(*(end - start))), 1e-6)
            outward = np.array([direction[1], -direction[0]], np.float32)
            if outward @ ((start + end) / 2 - centre) < 0:
                outward = -outward
            directions.append((start, end, outward))
        inner = self._inner_frames(image, directions, offsets)
        holds = inner is not None
        notch_reach = int(np.ceil(p.max_frame_fraction / 2 * shorter))
        inner_reach = int(np.ceil((p.max_leak_fraction or 0.0) * shorter))
        sides = [(start, end, outward, *side_profile(image, start, end, outward, offsets))
                 for start, end, outward in directions]
        steps: list[float | None] = []
        colours: tuple[np.ndarray, np.ndarray] | None = None  # the frame's and the wall's
        if inner is not None:
            width, frame, held = inner
            # The wall just outside the sides that hold their frame.
            wall = np.median([side[3][:_EDGE_PX + 2].mean(axis=0)
                              for side, holding in zip(sides, held, strict=True) if holding],
                             axis=0)
            colours = frame, wall
            steps = [self._missing_side(profile, texture, frame, width, wall,
                                        float(offsets[0]))
                     for _, _, _, profile, texture in sides]
        else:
            for _, _, _, profile, texture in sides:
                step = frame_step(profile, texture, p, _WALL_PX)
                steps.append(None if step is None else float(offsets[0]) + step)
        if not holds:
            steps = consistent(steps)
        found = [step for step in steps if step is not None]
        framed = len(found) if inner is None else sum(
            held or step is not None for held, step in zip(inner[2], steps, strict=True))
        if framed < min_frame_sides:
            return None
        shifts: list[float | tuple[float, float]] = []
        for (start, end, outward, profile, texture), step in zip(sides, steps, strict=True):
            if step is None and found and not holds:
                # The other sides show the frame's width: look for a fainter edge near it
                # (a frame shaded to within a few levels of the wall on this side).
                guided = faint_step(profile, float(np.median(found)) - float(offsets[0]),
                                    p.min_contrast_levels / 2)
                step = None if guided is None else float(offsets[0]) + guided
            if step is None:
                # No frame beyond: the region's own edge, to a fraction of a pixel (a contour
                # runs through the centres of its edge pixels, inside the edge), or the
                # frame's edge inside it where the mask took some wall along the frame.
                inside = (inner_edge(image, start, end, outward, inner_reach, p)
                          if ragged and p.max_leak_fraction is not None else None)
                if inside is None:
                    # A region that holds its frame may hold it in notches (a mask at the
                    # frame's edge): on a smooth wall its edge is then read out to half the
                    # frame search (on brick, that would reach the next course's joint).
                    smooth = float(np.median(texture[-_WALL_PX:])) <= p.min_contrast_levels
                    beyond = notch_reach if holds and smooth else 0
                    across = np.arange(-3, 4 + beyond, dtype=np.float32)
                    shifts.append(edge_line(image, start, end, outward,
                                            p.min_contrast_levels, across,
                                            colours if beyond else None))
                    continue
                moved_start, moved_end = start + inside * outward, end + inside * outward
                near = edge_line(image, moved_start, moved_end, outward, p.min_contrast_levels)
                shifts.append((inside + near[0], inside + near[1]))
                continue
            shifts.append(step)
        if not any(s != 0 and s != (0.0, 0.0) for s in shifts):
            return blob
        grown = blob_from_contour(grown_quad(quad, shifts).reshape(-1, 1, 2))
        grown.label, grown.extra = blob.label, blob.extra
        return grown

    def _bitten(self, image: np.ndarray, blob: Blob) -> Blob | None:
        """A ragged region as the window whose glass it is part of: its minimum-area
        rectangle grown to a frame found beyond `min_bitten_frame_sides` of its sides, or
        None. A hole's rectangle has wall beyond its sides, not a frame's flat run and step."""
        p: FrameEdgesParams = self.params
        if p.min_bitten_frame_sides is None:
            return None
        box = cv2.boxPoints(cv2.minAreaRect(blob.points)).astype(np.float32)
        rectangle = blob_from_contour(box.reshape(-1, 1, 2))
        if blob.area_px < p.min_bitten_fill * rectangle.area_px:
            return None
        rectangle.label, rectangle.extra = blob.label, blob.extra
        return self._outer(image, rectangle, min_frame_sides=p.min_bitten_frame_sides)

    def process(self, ctx: FrameContext) -> None:
        p: FrameEdgesParams = self.params
        image = ctx.image.astype(np.float32)
        regions: list[Blob] = []
        grown: list[int] = []
        for blob in ctx.contours:
            ragged = rectangularity(blob) < p.min_rectangularity
            if ragged:
                blob = trimmed(blob, p) or blob
            if rectangularity(blob) < p.min_rectangularity and p.min_hull_fill is not None:
                blob = filled(blob, p) or blob
            if rectangularity(blob) >= p.min_rectangularity:
                outer = self._outer(image, blob, ragged)
            else:
                outer = self._bitten(image, blob)
            if outer is not None and outer is not blob:
                grown.append(len(regions))
                blob = outer
            regions.append(blob)
        if p.join_met_frames:
            regions = join_met_frames(regions, grown, p.min_aligned_share)
        ctx.contours = regions
