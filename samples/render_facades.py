"""Render deterministic synthetic building facades with entry-point ground truth.

Seed report 001 (a search-and-rescue drone) finds windows and broken-wall holes on a
building's outer wall in the front camera by Canny edges, dilation and polygon fitting, and
turns their pixel areas into square metres. This script draws plain painted and brick walls
seen by a 1280x720 pinhole camera (f = 900 px), facing the wall or yawed up to 10 degrees,
with framed windows of the report's four Table-3 sizes (1 to 4 panes, frames of eight
colours, glass reflecting sky and clouds) and jagged holes, in field conditions (colour
casts, haze, dark and over-exposed pictures with sensor noise, heavy JPEG compression), and
writes JPEG pictures, a calibration picture and exact per-object truth as JSON lines. The
truth of a window is its outer frame. `--held-out-seed N` draws random facades instead, for
a test set that was never looked at while choosing a pipeline's parameters.

Geometry: the camera looks along +Z with x right and y down. The wall is a plane met by the
optical axis at ``distance_m``; wall coordinates (u, v) are metres from that point, u along the
wall to the right, v down. The camera is yawed by ``yaw_deg`` about the vertical axis, so with a
positive yaw the wall recedes to the right. Wall metres map to pixels by one homography, and
every edge is drawn by sampling wall coordinates at SUPERSAMPLE x SUPERSAMPLE points per pixel
and area-averaging, so straight wall edges stay straight and anti-aliased.

Pixel coordinates follow OpenCV: the centre of pixel (i, j) is at (i, j). Every random choice
comes from ``numpy.random.default_rng`` with fixed seeds, so the bytes are the same run to run.

Usage: ``python samples/render_facades.py [--out DIR] [--held-out-seed N --count K]``; the
default folder is ``facades`` next to this script. The "file" of each truth row is relative
to the parent of that folder (``samples/`` by default).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

WIDTH, HEIGHT = 1280, 720
FOCAL_PX = 900.0
PRINCIPAL = ((WIDTH - 1) / 2.0, (HEIGHT - 1) / 2.0)
SUPERSAMPLE = 3  # samples per pixel along each axis for every sharp edge
JPEG_QUALITY = 80  # a drone camera's stills; the jpeg condition goes far lower
BASE_SEED = 1001
FOLDER_NAME = "facades"
TRUTH_NAME = "truth.jsonl"

MARGIN_PX = 12.0  # every entry point keeps this far inside the frame
GAP_PX = 16.0  # and its bounding box this far from any other one
WALL_THICKNESS_M = 0.25  # a hole is a tunnel this deep; its back opening shows through it

BRICK_W, BRICK_H, MORTAR_M = 0.215, 0.065, 0.010
MORTAR_SHADOW_M = 0.004  # the brick above shades the top of each recessed bed joint

# Table 3 of the seed report gives areas; these outer frame sizes have exactly those areas.
WINDOW_SIZES = {1: (0.40, 0.55), 2: (0.50, 0.74), 3: (0.80, 0.90), 4: (1.00, 1.06)}
HOLE_VERTICES = (7, 14)
HOLE_MAX_SIDE = 0.2  # no side of a hole may exceed this fraction of its perimeter
HOLE_MIN_TURN_DEG = 12.0  # nor run on almost straight into the next one

Row = dict[str, Any]
Colour = tuple[float, float, float]  # BGR, 0..255

PAINT = ((176, 194, 208), (186, 188, 186), (150, 196, 214), (196, 200, 204))
BRICK_RED: Colour = (62, 80, 152)
MORTAR: Colour = (158, 166, 172)
# Window frames lighter or darker than the glass, some close to a wall's own brightness.
FRAME_COLOURS: dict[str, Colour] = {
    "white": (226, 229, 231),
    "cream": (196, 222, 232),
    "light-grey": (178, 182, 184),
    "silver": (160, 163, 166),
    "wood": (70, 112, 162),
    "green": (52, 76, 44),
    "brown": (40, 56, 84),
    "anthracite": (64, 62, 60),
}
FRAME_WHITE: Colour = FRAME_COLOURS["white"]
FRAME_WIDTH_M = (0.035, 0.07)
BAR_FRACTION = (0.02, 0.08)  # mullion and transom widths, fraction of the window's size
GLASS: Colour = (44, 39, 35)
SKY: Colour = (150, 130, 112)
CLOUD: Colour = (225, 222, 218)
INTERIOR: Colour = (30, 32, 35)
RUBBLE = {"plain": (98, 108, 118), "brick": (58, 72, 120)}

#: Light, air and camera conditions a facade is seen in (see apply_condition).
CONDITIONS = ("normal", "warm", "blue", "haze", "dark", "bright", "jpeg")


@dataclass(frozen=True)
class Entry:
    """An entry point placed on the wall; centre is its bounding-box centre in wall metres."""

    label: str  # "window" | "hole"
    centre: tuple[float, float]
    type: int | None = None  # Table-3 type of a window
    area_m2: float = 0.0  # area of a hole
    panes: int = 1  # a window's panes, 1 to 4, split by mullions (vertical) and transoms


@dataclass(frozen=True)
class Facade:
    """One picture: wall kind, camera pose and what is on the wall."""

    name: str
    wall: str  # "plain" | "brick"
    distance_m: float
    yaw_deg: float
    entries: tuple[Entry, ...]
    seed: int
    condition: str = "normal"  # one of CONDITIONS: light, air and camera in the field


@dataclass(frozen=True)
class Placed:
    """An entry point with its outline fixed: wall polygon in metres and its drawing style."""

    entry: Entry
    outline: np.ndarray  # (n, 2) wall metres, the outer boundary
    frame_m: float = 0.0  # window frame width
    frame_colour: Colour = FRAME_WHITE
    mullions: tuple[float, ...] = ()  # vertical bars, as fractions of the glass width
    transom: float | None = None  # a horizontal bar, as a fraction of the glass height
    mullions_below_transom: bool = False  # the mullions stop at the transom
    bar_m: tuple[float, float] = (0.0, 0.0)  # widths of the mullions and of the transom
    reflection: float = 0.15  # how much sky the glass reflects


def _w(t: int, u: float, v: float, panes: int = 1) -> Entry:
    """A window of Table-3 type t at wall position (u, v) with 1 to 4 panes."""
    return Entry("window", (u, v), type=t, panes=panes)


def _h(area_m2: float, u: float, v: float) -> Entry:
    """A broken-wall hole of the given area at wall position (u, v)."""
    return Entry("hole", (u, v), area_m2=area_m2)


# Hand-placed layouts. Every window type appears at least twice, with 1 to 4 panes. The 0.20
# m2 holes at 5 and 6 m and the 0.22 m2 one at 6 m image to 6480, 4500 and 4950 px, under the
# report's 7000 px. The last facades are seen in the field conditions of CONDITIONS.
FACADES = (
    Facade("plain-2m", "plain", 2.0, 0.0, (_w(3, -0.6, -0.02, 4), _h(0.30, 0.7, 0.1)), 1),
    Facade(
        "plain-3m",
        "plain",
        3.0,
        0.0,
        (_w(1, -1.45, -0.35), _w(2, -0.2, -0.3, 3), _h(0.45, 1.2, 0.35)),
        2,
    ),
    Facade(
        "plain-4m",
        "plain",
        4.0,
        0.0,
        (_w(4, -1.9, -0.3, 4), _w(1, -0.5, -0.45, 2), _w(2, 0.8, -0.4), _h(0.25, 2.1, 0.6)),
        3,
    ),
    Facade(
        "plain-5m",
        "plain",
        5.0,
        0.0,
        (_w(3, -2.0, -0.4, 3), _w(2, 0.2, -0.5, 2), _h(0.20, 2.3, 0.7)),
        4,
    ),
    Facade(
        "plain-6m",
        "plain",
        6.0,
        0.0,
        (_w(4, -2.9, -0.2), _w(1, -1.1, -0.6, 2), _w(3, 0.8, -0.3, 4), _h(0.20, 2.9, 0.9)),
        5,
    ),
    Facade("brick-2m", "brick", 2.0, 0.0, (_w(2, -0.75, -0.1, 2), _h(0.40, 0.6, 0.12)), 6),
    Facade(
        "brick-3m",
        "brick",
        3.0,
        0.0,
        (_w(3, -1.2, -0.25, 4), _w(1, 0.3, -0.4, 3), _h(0.60, 1.4, 0.4)),
        7,
    ),
    Facade(
        "brick-4m",
        "brick",
        4.0,
        0.0,
        (_w(4, -1.8, -0.3, 3), _w(2, 0.2, -0.45, 2), _h(0.30, 1.9, 0.55)),
        8,
    ),
    Facade(
        "brick-5m",
        "brick",
        5.0,
        0.0,
        (_w(1, -2.7, -0.5), _w(3, -1.1, -0.3, 2), _w(4, 0.9, -0.3, 4), _h(0.80, 2.6, 0.7)),
        9,
    ),
    Facade(
        "brick-6m",
        "brick",
        6.0,
        0.0,
        (_w(2, -3.1, -0.5, 3), _w(1, -1.5, -0.6, 2), _h(0.22, 0.4, 0.9), _w(4, 2.4, -0.3, 4)),
        10,
    ),
    Facade("plain-yaw5-3m", "plain", 3.0, 5.0, (_w(2, -1.0, -0.25, 2), _h(0.50, 0.9, 0.25)), 11),
    Facade(
        "plain-yaw10-5m",
        "plain",
        5.0,
        10.0,
        (_w(4, -1.8, -0.3, 4), _w(1, 0.4, -0.5), _h(0.30, 2.0, 0.6)),
        12,
    ),
    Facade(
        "brick-yaw5-5m",
        "brick",
        5.0,
        5.0,
        (_w(3, -1.6, -0.3, 3), _w(2, 0.3, -0.4, 2), _h(0.35, 2.0, 0.5)),
        13,
    ),
    Facade("brick-yaw10-3m", "brick", 3.0, 10.0, (_w(1, -1.1, -0.3, 2), _w(3, 0.6, -0.15, 4)), 14),
    Facade("plain-bare-3m", "plain", 3.0, 0.0, (), 15),
    Facade("brick-bare-3m", "brick", 3.0, 0.0, (), 16),
    Facade(
        "plain-warm-4m",
        "plain",
        4.0,
        0.0,
        (_w(3, -1.7, -0.3, 4), _w(1, 0.2, -0.4, 2), _h(0.35, 1.8, 0.5)),
        18,
        "warm",
    ),
    Facade("brick-blue-3m", "brick", 3.0, 0.0, (_w(2, -1.2, -0.3, 3), _w(3, 0.5, -0.2, 2)), 19,
           "blue"),
    Facade(
        "plain-haze-yaw-7-5m",
        "plain",
        5.0,
        -7.0,
        (_w(4, -1.6, -0.3, 4), _w(2, 0.5, -0.4), _h(0.40, 2.2, 0.6)),
        20,
        "haze",
    ),
    Facade("brick-dark-3m", "brick", 3.0, 0.0, (_w(3, -1.0, -0.25, 4), _h(0.45, 1.0, 0.4)), 21,
           "dark"),
    Facade(
        "plain-bright-3m",
        "plain",
        3.0,
        0.0,
        (_w(2, -1.2, -0.3, 2), _w(1, 0.2, -0.4, 3), _h(0.30, 1.4, 0.4)),
        22,
        "bright",
    ),
    Facade(
        "brick-jpeg-yaw8-4m",
        "brick",
        4.0,
        8.0,
        (_w(4, -1.5, -0.3, 3), _w(1, 0.5, -0.4, 4), _h(0.30, 1.9, 0.5)),
        23,
        "jpeg",
    ),
    Facade("plain-bare-haze-4m", "plain", 4.0, 0.0, (), 24, "haze"),
    Facade("brick-bare-dark-3m", "brick", 3.0, 0.0, (), 25, "dark"),
)
CALIBRATION = Facade("calibration-type1-1m", "plain", 1.0, 0.0, (_w(1, 0.0, 0.0),), 17)


# --------------------------------------------------------------------------- geometry


def homography(distance_m: float, yaw_deg: float, depth_m: float = 0.0) -> np.ndarray:
    """3x3 map from wall metres (u, v, 1) to pixels, for a plane depth_m behind the surface.

    The wall's right and down unit vectors in the camera frame are (cos a, 0, sin a) and
    (0, 1, 0); its normal away from the camera is (-sin a, 0, cos a).
    """
    a = math.radians(yaw_deg)
    k = np.array([[FOCAL_PX, 0.0, PRINCIPAL[0]], [0.0, FOCAL_PX, PRINCIPAL[1]], [0.0, 0.0, 1.0]])
    origin = np.array([0.0, 0.0, distance_m]) + depth_m * np.array([-math.sin(a), 0.0, math.cos(a)])
    basis = np.column_stack([(math.cos(a), 0.0, math.sin(a)), (0.0, 1.0, 0.0), origin])
    return k @ basis


def apply_h(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map (n, 2) points through a homography."""
    p = np.column_stack([points, np.ones(len(points))]) @ h.T
    return p[:, :2] / p[:, 2:3]


def polygon_area(points: np.ndarray) -> float:
    """Unsigned shoelace area."""
    x, y = points[:, 0], points[:, 1]
    return abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) / 2.0


def polygon_centroid(points: np.ndarray) -> tuple[float, float]:
    """Area centroid of a simple polygon."""
    x, y = points[:, 0], points[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    a = cross.sum() / 2.0
    return float(((x + xn) * cross).sum() / (6.0 * a)), float(((y + yn) * cross).sum() / (6.0 * a))


def pixel_bbox(polygon: np.ndarray) -> list[int]:
    """Integer [x, y, w, h] of the pixels whose area the polygon reaches into."""
    x0, y0 = polygon.min(axis=0)
    x1, y1 = polygon.max(axis=0)
    left, top = math.floor(x0 - 0.5) + 1, math.floor(y0 - 0.5) + 1
    right, bottom = math.ceil(x1 + 0.5) - 1, math.ceil(y1 + 0.5) - 1
    return [left, top, right - left + 1, bottom - top + 1]


def rectangle(centre: tuple[float, float], width: float, height: float) -> np.ndarray:
    """Corners clockwise on screen from the top left (v points down)."""
    cu, cv = centre
    w, h = width / 2.0, height / 2.0
    return np.array([[cu - w, cv - h], [cu + w, cv - h], [cu + w, cv + h], [cu - w, cv + h]])


def hole_outline(rng: np.random.Generator, entry: Entry) -> np.ndarray:
    """A jagged star-shaped polygon of exactly entry.area_m2, bbox centred on entry.centre.

    Radii jitter around an ellipse. Outlines with a side longer than HOLE_MAX_SIDE of the
    perimeter, or two sides meeting almost in line, are redrawn, so no long straight edge
    can pass for a window side.
    """
    while True:
        n = int(rng.integers(HOLE_VERTICES[0], HOLE_VERTICES[1] + 1))
        step = 2.0 * math.pi / n
        angles = rng.uniform(0.0, 2.0 * math.pi) + step * (np.arange(n) + rng.uniform(-0.3, 0.3, n))
        radii = rng.uniform(0.5, 1.0, n)
        aspect = rng.uniform(0.75, 1.35)
        pts = np.column_stack([aspect * radii * np.cos(angles), radii * np.sin(angles) / aspect])
        edges = np.roll(pts, -1, axis=0) - pts
        sides = np.hypot(*edges.T)
        heading = np.arctan2(edges[:, 1], edges[:, 0])
        turn = np.abs(np.angle(np.exp(1j * (heading - np.roll(heading, 1)))))
        sharp = turn.min() >= math.radians(HOLE_MIN_TURN_DEG)
        if sharp and sides.max() <= HOLE_MAX_SIDE * sides.sum():
            break
    pts *= math.sqrt(entry.area_m2 / polygon_area(pts))
    mid = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
    return pts - mid + np.array(entry.centre)


def window_bars(rng: np.random.Generator, panes: int) -> dict[str, Any]:
    """Mullion and transom layout splitting the glass into `panes` (1 to 4) panes."""
    if panes == 1:
        return {}
    if panes == 2:
        if rng.uniform() < 0.5:
            return {"mullions": (0.5,)}
        return {"transom": float(rng.uniform(0.3, 0.5))}
    if panes == 3:
        if rng.uniform() < 0.5:
            return {"mullions": (1 / 3, 2 / 3)}
        return {"mullions": (0.5,), "transom": float(rng.uniform(0.3, 0.45)),
                "mullions_below_transom": True}
    if panes == 4:
        return {"mullions": (0.5,), "transom": float(rng.uniform(0.3, 0.5))}
    raise ValueError(f"a window has 1 to 4 panes, not {panes}")


def place(rng: np.random.Generator, facade: Facade) -> list[Placed]:
    """Fix outlines and window styles: frame colour and width, bars, reflection."""
    placed = []
    for e in facade.entries:
        if e.label == "hole":
            placed.append(Placed(e, hole_outline(rng, e)))
            continue
        assert e.type is not None
        width, height = WINDOW_SIZES[e.type]
        names = list(FRAME_COLOURS)
        colour = FRAME_COLOURS[names[int(rng.integers(len(names)))]]
        bar = float(rng.uniform(*BAR_FRACTION))
        placed.append(Placed(
            e,
            rectangle(e.centre, width, height),
            frame_m=float(rng.uniform(*FRAME_WIDTH_M)),
            frame_colour=colour,
            bar_m=(bar * width, bar * height),
            reflection=float(rng.uniform(0.05, 0.5)),
            **window_bars(rng, e.panes),
        ))
    return placed


def check_layout(facade: Facade, placed: Sequence[Placed]) -> None:
    """Every entry point fully inside the frame, none touching another."""
    h = homography(facade.distance_m, facade.yaw_deg)
    boxes = []
    for p in placed:
        poly = apply_h(h, p.outline)
        x0, y0 = poly.min(axis=0)
        x1, y1 = poly.max(axis=0)
        right, bottom = WIDTH - 1 - MARGIN_PX, HEIGHT - 1 - MARGIN_PX
        if min(x0, y0) < MARGIN_PX or x1 > right or y1 > bottom:
            raise ValueError(f"{facade.name}: {p.entry} leaves the frame")
        for b in boxes:
            apart = x0 > b[2] + GAP_PX or b[0] > x1 + GAP_PX
            if not (apart or y0 > b[3] + GAP_PX or b[1] > y1 + GAP_PX):
                raise ValueError(f"{facade.name}: {p.entry} touches another entry point")
        boxes.append((x0, y0, x1, y1))


# --------------------------------------------------------------------------- sampling


def sample_axes(step: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates of the step x step sub-sample centres along x and y."""
    xs = (np.arange(WIDTH * step, dtype=np.float64) + 0.5) / step - 0.5
    ys = (np.arange(HEIGHT * step, dtype=np.float64) + 0.5) / step - 0.5
    return xs, ys


def wall_coords(h: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wall metres (u, v) seen at every pixel position of the grid xs x ys (float32)."""
    g = np.linalg.inv(h)
    x, y = xs[None, :], ys[:, None]
    den = g[2, 0] * x + g[2, 1] * y + g[2, 2]
    u = (g[0, 0] * x + g[0, 1] * y + g[0, 2]) / den
    v = (g[1, 0] * x + g[1, 1] * y + g[1, 2]) / den
    return u.astype(np.float32), v.astype(np.float32)


def inside(u: np.ndarray, v: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test of every sample against a wall polygon."""
    result = np.zeros(u.shape, bool)
    corners = polygon.tolist()
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1], strict=True):
        if y0 == y1:
            continue
        crosses = (v < y0) != (v < y1)
        x_at = x0 + (v - y0) * ((x1 - x0) / (y1 - y0))
        result ^= crosses & (u < x_at)
    return result


def wall_noise(
    rng: np.random.Generator, u: np.ndarray, v: np.ndarray, cell_m: float, octaves: int = 3
) -> np.ndarray:
    """Fractal value noise in [-1, 1] fixed to the wall: random grids bicubically sampled."""
    u0, v0 = float(u.min()), float(v.min())
    span_u, span_v = float(u.max()) - u0, float(v.max()) - v0
    total = np.zeros(u.shape, np.float32)
    weight = 0.0
    for octave in range(octaves):
        cell = cell_m / 2**octave
        grid = rng.uniform(-1.0, 1.0, (int(span_v / cell) + 5, int(span_u / cell) + 5))
        mx = ((u - u0) / cell + 2.0).astype(np.float32)
        my = ((v - v0) / cell + 2.0).astype(np.float32)
        total += cv2.remap(grid.astype(np.float32), mx, my, cv2.INTER_CUBIC) / 2**octave
        weight += 1.0 / 2**octave
    return np.clip(total / weight, -1.0, 1.0)


# --------------------------------------------------------------------------- drawing


def brick_albedo(rng: np.random.Generator, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Running-bond bricks with per-brick colour and recessed mortar joints, float BGR."""
    course, pitch = BRICK_H + MORTAR_M, BRICK_W + MORTAR_M
    rows, cols = 97, 101  # colour table; prime sizes hide the repeat
    shade = np.clip(rng.normal(1.0, 0.08, (rows * cols, 1)), 0.78, 1.22)
    shade[rng.uniform(size=rows * cols) < 0.04] *= 0.75  # a few over-burnt bricks
    tint = rng.normal(0.0, 1.0, (rows * cols, 3)) * (3.0, 4.0, 7.0)
    table = (np.float32(BRICK_RED) * shade + tint).astype(np.float32)
    s = v / np.float32(course) + np.float32(rng.uniform())
    row = np.floor(s)
    fv = (s - row) * np.float32(course)
    t = u / np.float32(pitch) + np.float32(rng.uniform()) + 0.5 * (row.astype(np.int32) & 1)
    col = np.floor(t)
    fu = (t - col) * np.float32(pitch)
    index = np.mod(row.astype(np.int32), rows) * cols + np.mod(col.astype(np.int32), cols)
    # Mortar is the table's last entry: one gather paints bricks and joints alike.
    table = np.vstack([table, np.float32(MORTAR)[None]])
    index[(fu > BRICK_W) | (fv > BRICK_H)] = rows * cols
    img = np.take(table, index, axis=0)
    img[(fv > BRICK_H) & (fv < BRICK_H + MORTAR_SHADOW_M)] *= 0.72
    return img


def draw_window(
    img: np.ndarray, u: np.ndarray, v: np.ndarray, p: Placed, rng: np.random.Generator
) -> np.ndarray:
    """Frame, panes reflecting sky, clouds and a glare streak, and bars; returns the outer mask."""
    e = p.entry
    assert e.type is not None
    width, height = WINDOW_SIZES[e.type]
    a, b = u - e.centre[0], v - e.centre[1]
    outer = (np.abs(a) <= width / 2.0) & (np.abs(b) <= height / 2.0)
    frame = np.float32(p.frame_colour) * (1.0 - 0.04 * b / height)[..., None]
    img[outer] = frame[outer]
    gw, gh = width / 2.0 - p.frame_m, height / 2.0 - p.frame_m
    glass = (np.abs(a) <= gw) & (np.abs(b) <= gh)
    top = np.clip((gh - b) / (2.0 * gh), 0.0, 1.0)  # 1 at the top of the glass
    glare_at = rng.uniform(-0.3, 0.3) * width
    glare = np.exp(-(((a + 0.7 * b - glare_at) / (0.12 * width)) ** 2))
    reflect = p.reflection * (0.4 + 0.6 * top**2) + rng.uniform(0.03, 0.12) * glare
    reflect += 0.05 * wall_noise(rng, u, v, 0.15, octaves=2)
    cloud = rng.uniform(0.0, 0.35) * np.clip(2.0 * wall_noise(rng, u, v, 0.3, octaves=2), 0, 1)
    shadow = np.where((b + gh < 0.025) | (a + gw < 0.015), 0.7, 1.0)  # under the top, left bars
    pane = (np.float32(GLASS) * shadow[..., None] + np.float32(SKY) * reflect[..., None]
            + np.float32(CLOUD) * cloud[..., None])
    img[glass] = pane[glass]
    bars = np.zeros_like(glass)
    reach = np.ones_like(glass)
    if p.transom is not None:
        at = -gh + p.transom * 2.0 * gh
        bars |= glass & (np.abs(b - at) <= p.bar_m[1] / 2.0)
        if p.mullions_below_transom:
            reach = b >= at
    for m in p.mullions:
        bars |= glass & reach & (np.abs(a - (-gw + m * 2.0 * gw)) <= p.bar_m[0] / 2.0)
    img[bars] = frame[bars]
    return outer


def draw_hole(
    img: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    p: Placed,
    back: np.ndarray,
    wall: str,
    rng: np.random.Generator,
) -> np.ndarray:
    """A jagged opening: broken tunnel sides around a dark room; returns the outer mask.

    back is the tunnel's far opening mapped onto the wall plane; where the front opening
    does not overlap it, the camera sees the tunnel sides (lit bottom, shaded top).
    """
    outer = inside(u, v, p.outline)
    through = outer & inside(u, v, back)
    cv = p.entry.centre[1]
    half_h = float(np.ptp(p.outline[:, 1])) / 2.0
    rough = wall_noise(rng, u, v, 0.05, octaves=3)
    lit = 0.8 + 0.3 * np.clip((v - cv) / half_h, -1.0, 1.0) + 0.2 * rough
    sides = np.float32(RUBBLE[wall]) * lit[..., None]
    img[outer] = sides[outer]
    room = 1.0 + 0.45 * wall_noise(rng, u, v, 0.12, octaves=3)
    room *= 0.85 + 0.3 * np.clip((v - cv) / half_h, -1.0, 1.0)
    dark = np.float32(INTERIOR) * room[..., None]
    img[through] = dark[through]
    return outer


def roi_slices(polygon_px: np.ndarray, step: int) -> tuple[slice, slice]:
    """Sub-sample rows and columns covering a pixel polygon plus a 2 px border."""
    x0, y0 = polygon_px.min(axis=0) - 2.0
    x1, y1 = polygon_px.max(axis=0) + 2.0
    c0 = max(0, math.floor((x0 + 0.5) * step))
    r0 = max(0, math.floor((y0 + 0.5) * step))
    c1 = min(WIDTH * step, math.ceil((x1 + 0.5) * step))
    r1 = min(HEIGHT * step, math.ceil((y1 + 0.5) * step))
    return slice(r0, r1), slice(c0, c1)


def wall_gain(facade: Facade, rng: np.random.Generator) -> np.ndarray:
    """Smooth brightness texture of the wall surface at pixel resolution (about 1)."""
    xs, ys = sample_axes(1)
    u, v = wall_coords(homography(facade.distance_m, facade.yaw_deg), xs, ys)
    if facade.wall == "plain":
        return 1.0 + 0.03 * wall_noise(rng, u, v, 0.6, 4) + 0.012 * wall_noise(rng, u, v, 0.03, 2)
    return 1.0 + 0.05 * wall_noise(rng, u, v, 0.8, 3) + 0.07 * wall_noise(rng, u, v, 0.012, 2)


def light_gain(rng: np.random.Generator) -> np.ndarray:
    """A gentle linear illumination gradient times a slight lens vignette."""
    ys, xs = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    nx, ny = (xs - PRINCIPAL[0]) / PRINCIPAL[0], (ys - PRINCIPAL[1]) / PRINCIPAL[1]
    gx, gy = rng.uniform(-0.06, 0.06), rng.uniform(-0.06, 0.0)
    return (1.0 + gx * nx + gy * ny) * (1.0 - 0.05 * (nx**2 + ny**2) / 2.0)


def apply_condition(img: np.ndarray, condition: str, rng: np.random.Generator) -> np.ndarray:
    """The scene's light as the camera records it, sensor noise included (float BGR).

    warm and blue are global colour casts (tungsten light, shade or a white balance set for
    the other); haze blends every pixel towards a pale airlight; dark is about 1/5 of the
    exposure with stronger read and shot noise; bright over-exposes by 1.5-1.9x and clips.
    """
    noise_sigma = 1.0
    if condition == "warm":
        img *= np.float32([0.62, 0.9, 1.18]) * rng.uniform(0.95, 1.05, 3).astype(np.float32)
    elif condition == "blue":
        img *= np.float32([1.25, 1.0, 0.68]) * rng.uniform(0.95, 1.05, 3).astype(np.float32)
    elif condition == "haze":
        amount = np.float32(rng.uniform(0.35, 0.55))
        airlight = np.float32([205, 200, 192]) * np.float32(rng.uniform(0.9, 1.05))
        img = img * (1 - amount) + airlight * amount
    elif condition == "dark":
        img *= np.float32(rng.uniform(0.14, 0.22))
        shot = rng.normal(0.0, 1.0, img.shape).astype(np.float32) * np.sqrt(np.maximum(img, 0))
        img += 0.5 * shot
        noise_sigma = 2.5
    elif condition == "bright":
        img *= np.float32(rng.uniform(1.25, 1.45))
        knee = np.float32(200.0)
        img = np.where(img > knee, knee + 55.0 * np.tanh((img - knee) / 55.0), img)
        noise_sigma = 2.0
    elif condition not in ("normal", "jpeg"):
        raise ValueError(f"unknown condition {condition!r}; one of {', '.join(CONDITIONS)}")
    return img + rng.normal(0.0, noise_sigma, img.shape).astype(np.float32)


def jpeg_quality(facade: Facade) -> int:
    """JPEG_QUALITY, or a heavy 22-35 for the compression condition."""
    if facade.condition != "jpeg":
        return JPEG_QUALITY
    return int(np.random.default_rng([BASE_SEED, facade.seed, 2]).integers(22, 36))


def render_facade(facade: Facade, placed: Sequence[Placed]) -> np.ndarray:
    """Compose wall, entry points, lighting, field condition and sensor noise (BGR uint8)."""
    rng = np.random.default_rng([BASE_SEED, facade.seed, 1])
    step = SUPERSAMPLE
    h = homography(facade.distance_m, facade.yaw_deg)
    xs, ys = sample_axes(step)
    if facade.wall == "brick":
        img = brick_albedo(rng, *wall_coords(h, xs, ys))
    else:
        paint = PAINT[int(rng.integers(len(PAINT)))]
        img = np.empty((HEIGHT * step, WIDTH * step, 3), np.float32)
        img[:] = paint
    cover = np.zeros(img.shape[:2], np.float32)
    to_front = np.linalg.inv(h) @ homography(facade.distance_m, facade.yaw_deg, WALL_THICKNESS_M)
    for p in placed:
        rows, cols = roi_slices(apply_h(h, p.outline), step)
        u, v = wall_coords(h, xs[cols], ys[rows])
        patch = img[rows, cols]
        if p.entry.label == "window":
            mask = draw_window(patch, u, v, p, rng)
        else:
            mask = draw_hole(patch, u, v, p, apply_h(to_front, p.outline), facade.wall, rng)
        cover[rows, cols][mask] = 1.0
    small = cv2.resize(img, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)
    wall_part = 1.0 - cv2.resize(cover, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)
    texture = 1.0 + wall_part * (wall_gain(facade, rng) - 1.0)
    small *= (texture * light_gain(rng))[..., None]
    small = apply_condition(small, facade.condition, rng)
    return np.clip(small + 0.5, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- held-out sets


def random_facade(rng: np.random.Generator, name: str, seed: int) -> Facade:
    """A facade with a random wall, pose, condition and 0 to 4 windows plus maybe a hole."""
    wall = ("plain", "brick")[int(rng.integers(2))]
    distance = round(float(rng.uniform(2.0, 6.0)), 2)
    yaw = 0.0 if rng.uniform() < 0.4 else round(float(rng.uniform(-10.0, 10.0)), 1)
    condition = "normal" if rng.uniform() < 0.3 else CONDITIONS[int(rng.integers(1, 7))]
    half_u = 0.62 * distance * WIDTH / (2 * FOCAL_PX)  # centres keep clear of the edges
    half_v = 0.8 * distance * HEIGHT / (2 * FOCAL_PX)
    wanted = 0 if rng.uniform() < 0.08 else int(rng.integers(1, 5))
    entries: list[Entry] = []
    for _ in range(300):
        if len(entries) == wanted:
            break
        at = (float(rng.uniform(-half_u, half_u)), float(rng.uniform(-half_v, half_v)))
        if rng.uniform() < 0.25:
            candidate = _h(round(float(rng.uniform(0.15, 0.8)), 2), *at)
        else:
            candidate = _w(int(rng.integers(1, 5)), *at, int(rng.integers(1, 5)))
        trial = Facade(name, wall, distance, yaw, (*entries, candidate), seed, condition)
        try:
            check_layout(trial, place(np.random.default_rng([BASE_SEED, seed, 0]), trial))
        except ValueError:
            continue
        entries.append(candidate)
    return Facade(name, wall, distance, yaw, tuple(entries), seed, condition)


def random_facades(seed: int, count: int) -> tuple[Facade, ...]:
    """`count` random facades from `seed`, named after it so they never pass for the shipped."""
    rng = np.random.default_rng([BASE_SEED, seed])
    facades = []
    for i in range(count):
        draft = random_facade(rng, "", seed * 1000 + i)
        name = f"s{seed}-{i:03d}-{draft.wall}-{draft.condition}-{draft.distance_m:g}m"
        facades.append(Facade(name, draft.wall, draft.distance_m, draft.yaw_deg, draft.entries,
                              draft.seed, draft.condition))
    return tuple(facades)


# --------------------------------------------------------------------------- truth and output


def truth_object(p: Placed, h: np.ndarray) -> Row:
    """One truth object: metric size on the wall and its projected outline in pixels."""
    poly = apply_h(h, p.outline)
    e = p.entry
    width, height = (float(x) for x in np.ptp(p.outline, axis=0))
    area = e.area_m2 if e.type is None else math.prod(WINDOW_SIZES[e.type])
    x, y, w, hh = pixel_bbox(poly)
    cx, cy = polygon_centroid(poly)
    return {
        "label": e.label,
        "type": e.type,
        "panes": e.panes if e.label == "window" else None,
        "area_m2": round(area, 6),
        "width_m": round(width, 4),
        "height_m": round(height, 4),
        "polygon": [[round(float(a), 3), round(float(b), 3)] for a, b in poly],
        "bbox": [x, y, w, hh],
        "bbox_center": [x + (w - 1) / 2.0, y + (hh - 1) / 2.0],
        "centroid": [round(cx, 3), round(cy, 3)],
    }


def write_picture(path: Path, img: np.ndarray, quality: int = JPEG_QUALITY) -> None:
    """Baseline JPEG at `quality` (libjpeg output is byte-for-byte repeatable)."""
    ok, data = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError(f"JPEG encoding failed for {path}")
    path.write_bytes(data.tobytes())


def render_facades(folder: Path, held_out_seed: int | None = None, count: int = 40,
                   keep: Callable[[Facade], bool] | None = None) -> list[Row]:
    """Write every facade picture, the calibration picture and truth.jsonl into folder.

    Without `held_out_seed` these are the shipped, hand-placed FACADES; with it, `count`
    random facades drawn from that seed (a set held out from tuning). With `keep`, only the
    facades it accepts (each is drawn and placed from its own seed, so they come out as in
    the whole set). Returns the truth rows (the lines of truth.jsonl); each "file" is
    relative to folder's parent, e.g. "facades/plain-2m.jpg".
    """
    folder.mkdir(parents=True, exist_ok=True)
    facades = FACADES if held_out_seed is None else random_facades(held_out_seed, count)
    if keep is not None:
        facades = tuple(f for f in facades if keep(f))
    rows: list[Row] = []
    for facade in (*facades, CALIBRATION):
        placed = place(np.random.default_rng([BASE_SEED, facade.seed, 0]), facade)
        check_layout(facade, placed)
        write_picture(folder / f"{facade.name}.jpg", render_facade(facade, placed),
                      jpeg_quality(facade))
        h = homography(facade.distance_m, facade.yaw_deg)
        rows.append(
            {
                "file": f"{folder.name}/{facade.name}.jpg",
                "wall": facade.wall,
                "condition": facade.condition,
                "distance_m": facade.distance_m,
                "yaw_deg": facade.yaw_deg,
                "f_px": FOCAL_PX,
                "objects": [truth_object(p, h) for p in placed],
            }
        )
    (folder / TRUTH_NAME).write_text("".join(json.dumps(r) + "\n" for r in rows))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Render the facade set and its truth into --out, one line per file written."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).resolve().parent / FOLDER_NAME,
        help=f"output folder (default: {FOLDER_NAME}/ next to this script)",
    )
    parser.add_argument("--held-out-seed", type=int, default=None,
                        help="render COUNT random facades from this seed instead")
    parser.add_argument("--count", type=int, default=40, help="facades in a held-out set")
    args = parser.parse_args(argv)
    out: Path = args.out
    rows = render_facades(out, args.held_out_seed, args.count)
    for row in rows:
        path = out.parent / row["file"]
        print(f"{path}  objects={len(row['objects'])}  bytes={path.stat().st_size}")
    truth = out / TRUTH_NAME
    print(f"{truth}  rows={len(rows)}  bytes={truth.stat().st_size}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
