"""Render deterministic synthetic drone-camera media with ground truth.

The seed detector (AR.Drone 2.0 front camera, 1280x720 at 30 fps) finds red
obstacles by HSV colour. This script draws a pinhole-projected, flat, red
obstacle approaching the camera over a low-saturation textured background with
clutter of other colours, encodes it as H.264, and writes per-frame ground
truth as JSON lines. Every random choice comes from ``numpy.random.default_rng``
with a fixed seed and libx264 runs single-threaded, so the bytes are the same
run to run.

Pixel coordinates follow OpenCV: the centre of pixel (i, j) is at (i, j).

Usage: ``python samples/render.py [--out DIR] [--frames N] [--seed S]``; the
default output folder is the one holding this script.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np

WIDTH, HEIGHT, FPS = 1280, 720, 30
FOCAL_PX = 700.0
PRINCIPAL = ((WIDTH - 1) / 2.0, (HEIGHT - 1) / 2.0)
CLIP_NAME = "red-obstacle"
DEFAULT_FRAMES = 150
DEFAULT_SEED = 2024
SEGMENT_FRAMES = 30
GAP_FRAMES = 6
# crf 23 left occasional 2x2 chroma blocks on orange edges at hue 4..5, S ~100.
X264_OPTIONS = {"preset": "medium", "crf": "20", "threads": "1"}

SHIFT = 4  # fractional bits for cv2 drawing coordinates
SUPERSAMPLE = 8  # obstacle coverage is drawn at 8x and area-averaged
PAD = 8  # background margin so sub-pixel camera shake never exposes an edge
SHAKE_MAX_PX = 0.75
# No clutter may enter this box; every obstacle projection must stay inside it.
KEEP_OUT = (400.0, 185.0, 880.0, 535.0)  # x0, y0, x1, y1
RED_HSV = (0, 215, 205)  # OpenCV HSV; B == G, hue 0 is the centre of the 175..5 band

Row = dict[str, Any]
Triple = tuple[int, int, int]  # an OpenCV HSV or BGR colour


@dataclass(frozen=True)
class Obstacle:
    """A flat red target facing the camera; sizes in cm, approach in metres."""

    name: str
    shape: str  # "rectangle" | "disc"
    width_cm: float
    height_cm: float
    area_cm2: float
    start_m: float
    end_m: float


def _disc(name: str, area_cm2: float, start_m: float, end_m: float) -> Obstacle:
    """Build a disc obstacle from its area (the seed's Table 1 gives areas)."""
    diameter = 2.0 * math.sqrt(area_cm2 / math.pi)
    return Obstacle(name, "disc", diameter, diameter, area_cm2, start_m, end_m)


# Table 1 of the seed report. C is tiny, so it starts closer than the others to
# keep its enclosing-circle radius above the detector's 10 px threshold.
OBSTACLES = (
    Obstacle("A", "rectangle", 35.0, 25.0, 875.0, 3.0, 0.8),
    Obstacle("B", "rectangle", 17.0, 11.0, 187.0, 3.0, 0.8),
    Obstacle("C", "rectangle", 8.2, 6.0, 49.2, 1.8, 0.5),
    _disc("D", 320.47, 3.0, 0.8),
)
OBSTACLE_BY_NAME = {o.name: o for o in OBSTACLES}


@dataclass(frozen=True)
class Pose:
    """Obstacle position in the camera frame (metres, Z forward)."""

    obstacle: Obstacle
    x_m: float
    y_m: float
    z_m: float


@dataclass(frozen=True)
class Projection:
    """The obstacle's image: centre and half extents in pixels."""

    pose: Pose
    u: float
    v: float
    half_w: float
    half_h: float


@dataclass(frozen=True)
class FramePlan:
    """What one frame shows: camera shake (px) and the obstacle, if any."""

    shake: tuple[float, float]
    projection: Projection | None


@dataclass(frozen=True)
class Clutter:
    """A distractor of a non-red colour, optionally oscillating or spinning."""

    kind: str  # "rect" | "disc" | "tri"
    hsv: Triple
    centre: tuple[float, float]
    size: tuple[float, float]  # width, height in px (disc/tri: diameter)
    amp: tuple[float, float] = (0.0, 0.0)
    period: float = 1.0  # frames per oscillation
    angle_deg: float = 0.0
    spin_deg: float = 0.0  # degrees per frame


# Hand-placed around KEEP_OUT; hues are OpenCV (0..179). Orange at hue 13 and
# magenta at 148 are the nearest-to-red distractors. White and dark gray are
# neutral (S 0..6): a faintly pink white pushed orange edges to hue 6.
CLUTTER = (
    Clutter("rect", (13, 230, 235), (150.0, 250.0), (120.0, 90.0), angle_deg=8.0),  # orange
    Clutter("disc", (18, 225, 240), (1120.0, 360.0), (90.0, 90.0), (0.0, 170.0), 150.0),  # orange
    Clutter("disc", (28, 200, 230), (300.0, 90.0), (100.0, 100.0)),  # yellow
    Clutter("rect", (60, 180, 170), (640.0, 630.0), (110.0, 70.0), (350.0, 0.0), 150.0),  # green
    Clutter(  # blue
        "rect", (110, 200, 180), (760.0, 95.0), (140.0, 70.0), (200.0, 0.0), 120.0, spin_deg=0.6
    ),
    Clutter(  # magenta
        "tri", (148, 190, 200), (120.0, 470.0), (100.0, 100.0), (0.0, 50.0), 80.0, spin_deg=1.5
    ),
    Clutter("disc", (140, 170, 190), (80.0, 80.0), (70.0, 70.0)),  # purple
    Clutter("rect", (100, 6, 245), (1150.0, 88.0), (150.0, 66.0)),  # white
    Clutter("rect", (0, 0, 65), (1180.0, 652.0), (140.0, 76.0)),  # dark gray
)


@dataclass(frozen=True)
class Scene:
    """Static parts of a clip: padded background and clutter phases."""

    background: np.ndarray  # uint8 BGR, (HEIGHT + 2 PAD, WIDTH + 2 PAD)
    phases: tuple[float, ...]  # one oscillation phase per CLUTTER item
    seed: int


# --------------------------------------------------------------------------- geometry


def project(pose: Pose, shake: tuple[float, float]) -> Projection:
    """Pinhole-project a fronto-parallel obstacle; shake shifts the image."""
    scale = FOCAL_PX / pose.z_m
    u = PRINCIPAL[0] + shake[0] + scale * pose.x_m
    v = PRINCIPAL[1] + shake[1] + scale * pose.y_m
    half_w = scale * pose.obstacle.width_cm / 200.0
    half_h = scale * pose.obstacle.height_cm / 200.0
    return Projection(pose, u, v, half_w, half_h)


def project_in_view(pose: Pose, shake: tuple[float, float]) -> Projection:
    """Project, refusing poses that leave KEEP_OUT (and so could meet clutter)."""
    proj = project(pose, shake)
    if not _inside(projection_box(proj), KEEP_OUT):
        raise ValueError(f"obstacle leaves the keep-out box: {proj}")
    return proj


def _inside(box: tuple[float, float, float, float], outer: Sequence[float]) -> bool:
    """Whether box (x0, y0, x1, y1) lies within outer."""
    return outer[0] <= box[0] and outer[1] <= box[1] and box[2] <= outer[2] and box[3] <= outer[3]


def _overlaps(a: Sequence[float], b: Sequence[float], margin: float = 0.0) -> bool:
    """Whether two (x0, y0, x1, y1) boxes come within margin of each other."""
    return not (
        a[2] + margin < b[0] or b[2] + margin < a[0] or a[3] + margin < b[1] or b[3] + margin < a[1]
    )


def projection_box(p: Projection) -> tuple[float, float, float, float]:
    """Continuous extent of the projected shape."""
    return (p.u - p.half_w, p.v - p.half_h, p.u + p.half_w, p.v + p.half_h)


def pixel_bbox(p: Projection) -> list[int]:
    """Integer [x, y, w, h] of the pixels the projected shape touches."""
    x0, y0, x1, y1 = projection_box(p)
    left, top = math.floor(x0 - 0.5) + 1, math.floor(y0 - 0.5) + 1
    right, bottom = math.ceil(x1 + 0.5) - 1, math.ceil(y1 + 0.5) - 1
    return [left, top, right - left + 1, bottom - top + 1]


def clutter_extent(c: Clutter) -> tuple[float, float, float, float]:
    """Conservative box swept by a clutter item over its whole motion."""
    if c.kind != "rect":
        half = (c.size[0] / 2.0,) * 2  # disc radius or triangle circumradius
    elif c.angle_deg or c.spin_deg:
        half = (math.hypot(*c.size) / 2.0,) * 2
    else:
        half = (c.size[0] / 2.0, c.size[1] / 2.0)
    rx, ry = abs(c.amp[0]) + half[0], abs(c.amp[1]) + half[1]
    return (c.centre[0] - rx, c.centre[1] - ry, c.centre[0] + rx, c.centre[1] + ry)


def _check_layout() -> None:
    """Keep clutter apart from each other and from the obstacle's region.

    Chroma subsampling blends neighbours; orange next to magenta would blend
    through red, so no two items may touch.
    """
    boxes = [clutter_extent(c) for c in CLUTTER]
    frame = (0.0, 0.0, WIDTH - 1.0, HEIGHT - 1.0)
    for i, box in enumerate(boxes):
        if not _inside(box, frame) or _overlaps(box, KEEP_OUT, margin=8.0):
            raise ValueError(f"clutter {i} leaves its band: {box}")
        for j in range(i):
            if _overlaps(box, boxes[j], margin=8.0):
                raise ValueError(f"clutter {i} and {j} overlap")


# --------------------------------------------------------------------------- planning


def _shake_track(rng: np.random.Generator, frames: int) -> np.ndarray:
    """Smoothed sub-pixel hand-held jitter, shape (frames, 2)."""
    raw = rng.normal(0.0, 0.35, size=(frames, 2))
    track = np.zeros_like(raw)
    for i in range(1, frames):
        track[i] = 0.6 * track[i - 1] + 0.4 * raw[i]
    return np.clip(track * 2.0, -SHAKE_MAX_PX, SHAKE_MAX_PX)


def _segment_poses(rng: np.random.Generator, obstacle: Obstacle, frames: int) -> list[Pose]:
    """A constant-speed approach with slight linear lateral drift."""
    x0, y0 = rng.uniform(-0.03, 0.03), rng.uniform(-0.015, 0.015)
    x1, y1 = x0 + rng.uniform(-0.02, 0.02), y0 + rng.uniform(-0.01, 0.01)
    s = np.linspace(0.0, 1.0, frames)
    z = obstacle.start_m + (obstacle.end_m - obstacle.start_m) * s
    xs, ys = x0 + (x1 - x0) * s, y0 + (y1 - y0) * s
    return [Pose(obstacle, float(x), float(y), float(d)) for x, y, d in zip(xs, ys, z, strict=True)]


def plan_clip(frames: int, seed: int) -> list[FramePlan]:
    """Lay out gap, approach, gap, approach ... cycling A-D, then a final gap."""
    rng = np.random.default_rng(seed)
    poses: list[Pose | None] = []
    k = 0
    while len(poses) + 2 * GAP_FRAMES + SEGMENT_FRAMES <= frames:
        poses += [None] * GAP_FRAMES
        poses += _segment_poses(rng, OBSTACLES[k % len(OBSTACLES)], SEGMENT_FRAMES)
        k += 1
    poses += [None] * (frames - len(poses))
    shake = _shake_track(rng, frames)
    plans = []
    for pose, (dx, dy) in zip(poses, shake, strict=True):
        jitter = (float(dx), float(dy))
        plans.append(FramePlan(jitter, project_in_view(pose, jitter) if pose else None))
    return plans


# --------------------------------------------------------------------------- drawing


def hsv_to_bgr(hsv: Triple) -> Triple:
    """Convert one OpenCV HSV triple to BGR."""
    b, g, r = cv2.cvtColor(np.uint8([[hsv]]), cv2.COLOR_HSV2BGR)[0, 0]
    return int(b), int(g), int(r)


def value_noise(
    rng: np.random.Generator, shape: tuple[int, int], cells: int, octaves: int = 4
) -> np.ndarray:
    """Smooth fractal noise in [-1, 1]: bicubic-upsampled random grids."""
    h, w = shape
    total = np.zeros(shape, np.float32)
    weight = 0.0
    for octave in range(octaves):
        n = cells * 2**octave
        grid = rng.uniform(-1.0, 1.0, size=(max(2, n * h // w + 1), n + 1)).astype(np.float32)
        total += cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC) / 2**octave
        weight += 1.0 / 2**octave
    return np.clip(total / weight, -1.0, 1.0)


def make_background(rng: np.random.Generator) -> np.ndarray:
    """Beige wall over a gray floor, textured only in brightness.

    Texture and light are multiplicative luminance, so hue and saturation stay
    those of the low-saturation base colours (S 48 wall, 6 floor). Both are
    warm: a bluish floor blended with orange edges into red-range chroma.
    """
    h, w = HEIGHT + 2 * PAD, WIDTH + 2 * PAD
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    horizon = 0.6 * h + 12.0 * np.sin(xs / w * math.pi)
    wall = ys < horizon
    base = np.where(
        wall[..., None],
        np.float32(hsv_to_bgr((17, 48, 190))),
        np.float32(hsv_to_bgr((20, 6, 150))),
    )
    texture = 0.07 * value_noise(rng, (h, w), 6)
    grain = value_noise(rng, (h, w), 80, octaves=2)
    floor_streaks = cv2.resize(value_noise(rng, (h, w // 8), 40, octaves=2), (w, h))
    texture += np.where(wall, 0.025 * grain, 0.05 * floor_streaks)
    light = 1.05 - 0.22 * np.hypot((xs - 0.3 * w) / w, (ys - 0.1 * h) / h)
    gain = (light * (1.0 + texture))[..., None]
    return np.clip(base * gain, 0, 255).astype(np.uint8)


def build_scene(seed: int) -> Scene:
    """Background texture and clutter phases for one seed."""
    _check_layout()
    rng = np.random.default_rng([seed, 1])
    background = make_background(rng)
    phases = tuple(float(p) for p in rng.uniform(0.0, 2.0 * math.pi, len(CLUTTER)))
    return Scene(background, phases, seed)


def _fixed(points: np.ndarray) -> np.ndarray:
    """Float pixel coordinates to cv2 fixed point with SHIFT fractional bits."""
    return np.round(points * (1 << SHIFT)).astype(np.int32)


def _clutter_polygon(c: Clutter, centre: np.ndarray, angle_deg: float) -> np.ndarray:
    """Vertices of a rect or triangle clutter item."""
    if c.kind == "rect":
        w, h = c.size[0] / 2.0, c.size[1] / 2.0
        local = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
    else:
        t = np.deg2rad([-90.0, 30.0, 150.0])
        local = c.size[0] / 2.0 * np.stack([np.cos(t), np.sin(t)], axis=1)
    a = math.radians(angle_deg)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return local @ rot.T + centre


def draw_clutter(img: np.ndarray, scene: Scene, frame: int, shake: tuple[float, float]) -> None:
    """Draw every clutter item at its position for this frame, anti-aliased."""
    for c, phase in zip(CLUTTER, scene.phases, strict=True):
        s = math.sin(2.0 * math.pi * frame / c.period + phase)
        centre = np.array(c.centre) + np.array(c.amp) * s + np.array(shake)
        colour = hsv_to_bgr(c.hsv)
        if c.kind == "disc":
            cx, cy = _fixed(centre)
            radius = round(c.size[0] / 2.0 * (1 << SHIFT))
            cv2.circle(img, (int(cx), int(cy)), radius, colour, -1, cv2.LINE_AA, SHIFT)
        else:
            poly = _clutter_polygon(c, centre, c.angle_deg + c.spin_deg * frame)
            cv2.fillPoly(img, [_fixed(poly)], colour, cv2.LINE_AA, SHIFT)


def obstacle_coverage(p: Projection, roi: tuple[int, int, int, int]) -> np.ndarray:
    """Fractional coverage (0..1) of the shape over roi (x, y, w, h).

    Drawn anti-aliased at SUPERSAMPLE x and area-averaged: cv2's LINE_AA fill
    alone grows shapes by ~0.5 px with a vertical bias of similar size; at 8x
    both shrink below 0.1 px, so the truth centre matches the pixels.
    """
    x, y, w, h = roi
    k = SUPERSAMPLE
    big = np.zeros((h * k, w * k), np.uint8)

    def to_big(px: float, py: float) -> np.ndarray:
        return np.array([(px - x + 0.5) * k - 0.5, (py - y + 0.5) * k - 0.5])

    if p.pose.obstacle.shape == "disc":
        cx, cy = _fixed(to_big(p.u, p.v))
        radius = round(p.half_w * k * (1 << SHIFT))
        cv2.circle(big, (int(cx), int(cy)), radius, 255, -1, cv2.LINE_AA, SHIFT)
    else:
        x0, y0, x1, y1 = projection_box(p)
        corners = np.array([to_big(x0, y0), to_big(x1, y0), to_big(x1, y1), to_big(x0, y1)])
        cv2.fillPoly(big, [_fixed(corners)], 255, cv2.LINE_AA, SHIFT)
    small = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    return small.astype(np.float32) / 255.0


def obstacle_texture(
    rng: np.random.Generator, shape: tuple[int, int], hsv: Triple = RED_HSV
) -> np.ndarray:
    """Saturated red (or `hsv`) with a light gradient and mild noise, float BGR.

    Shading is a brightness factor on all channels, so hue and saturation keep
    the base colour's values (H 0, S 215) before rounding.
    """
    h, w = shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    shade = 1.0 + 0.08 * (0.5 - xs / max(w, 1)) - 0.05 * (ys / max(h, 1) - 0.5)
    shade += 0.015 * rng.standard_normal((h, w)).astype(np.float32)
    if min(h, w) >= 8:
        shade += 0.03 * value_noise(rng, (h, w), 3, octaves=2)
    return np.float32(hsv_to_bgr(hsv)) * shade[..., None]


def draw_obstacle(
    img: np.ndarray, p: Projection, rng: np.random.Generator, hsv: Triple = RED_HSV
) -> None:
    """Alpha-blend the textured obstacle (colour `hsv`) into img over its bounding box."""
    bx, by, bw, bh = pixel_bbox(p)
    roi = (bx - 1, by - 1, bw + 2, bh + 2)
    alpha = obstacle_coverage(p, roi)[..., None]
    x, y, w, h = roi
    patch = img[y : y + h, x : x + w].astype(np.float32)
    red = obstacle_texture(rng, (h, w), hsv)
    img[y : y + h, x : x + w] = np.clip(patch * (1.0 - alpha) + red * alpha + 0.5, 0, 255)


def render_frame(scene: Scene, frame: int, plan: FramePlan) -> np.ndarray:
    """Compose background, clutter and obstacle for one frame (BGR uint8)."""
    dx, dy = plan.shake
    shift = np.float32([[1, 0, PAD - dx], [0, 1, PAD - dy]])
    img = cv2.warpAffine(
        scene.background, shift, (WIDTH, HEIGHT), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    )
    draw_clutter(img, scene, frame, plan.shake)
    if plan.projection is not None:
        draw_obstacle(img, plan.projection, np.random.default_rng([scene.seed, 2, frame]))
    return img


# --------------------------------------------------------------------------- truth and output


def truth_fields(p: Projection | None) -> Row:
    """Ground-truth fields shared by clip frames and stills."""
    if p is None:
        keys = ("obstacle", "shape", "area_cm2", "distance_m", "center", "bbox")
        return {"present": False, **dict.fromkeys(keys)}
    o = p.pose.obstacle
    return {
        "present": True,
        "obstacle": o.name,
        "shape": o.shape,
        "area_cm2": o.area_cm2,
        "distance_m": round(p.pose.z_m, 4),
        "center": [round(p.u, 3), round(p.v, 3)],
        "bbox": pixel_bbox(p),
    }


def write_jsonl(path: Path, rows: Sequence[Row]) -> None:
    """One compact JSON object per line."""
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


def render_clip(path: Path, frames: int = DEFAULT_FRAMES, seed: int = DEFAULT_SEED) -> list[Row]:
    """Encode a clip to path (H.264 mp4) and return one truth row per frame.

    With frames > 150 the A-D approach cycle repeats; drift and shake vary
    with the seed. Pass the rows to write_jsonl to save them.
    """
    scene, plans = build_scene(seed), plan_clip(frames, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows: list[Row] = []
    # faststart puts the index first, as cameras that stream their recordings do: a copy cut
    # short still opens and decodes up to the cut (the tests rely on that).
    muxer_options = {"movflags": "+faststart"}
    with av.open(str(path), mode="w", format="mp4", options=muxer_options) as container:
        stream = container.add_stream("libx264", rate=FPS, options=X264_OPTIONS)
        ctx = stream.codec_context
        ctx.width, ctx.height, ctx.pix_fmt = WIDTH, HEIGHT, "yuv420p"
        ctx.thread_count = 1
        for i, plan in enumerate(plans):
            frame = av.VideoFrame.from_ndarray(render_frame(scene, i, plan), format="bgr24")
            frame.pts, frame.time_base = i, Fraction(1, FPS)
            container.mux(stream.encode(frame))
            rows.append({"frame": i, "t": round(i / FPS, 6), **truth_fields(plan.projection)})
        container.mux(stream.encode(None))
    return rows


# name, obstacle, pose (x, y, z metres), seed, clutter frame
STILLS = (
    ("01-disc-near.png", "D", (0.03, -0.02, 1.0), 101, 17),
    ("02-rect-far.png", "B", (-0.04, 0.02, 3.0), 102, 44),
    ("03-clutter-only.png", None, None, 103, 71),
    ("04-rect-near.png", "A", (-0.02, 0.01, 0.9), 104, 96),
)


def render_images(folder: Path) -> list[Row]:
    """Write the PNG stills into folder/images and return their truth rows.

    Each row's "file" is relative to folder.
    """
    (folder / "images").mkdir(parents=True, exist_ok=True)
    rows: list[Row] = []
    for name, obstacle, xyz, seed, frame in STILLS:
        pose = Pose(OBSTACLE_BY_NAME[obstacle], *xyz) if obstacle and xyz else None
        proj = project_in_view(pose, (0.0, 0.0)) if pose else None
        img = render_frame(build_scene(seed), frame, FramePlan((0.0, 0.0), proj))
        rel = f"images/{name}"
        cv2.imwrite(str(folder / rel), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        rows.append({"file": rel, **truth_fields(proj)})
    return rows


def _summary(path: Path, frames: int) -> str:
    """One line: path, frame count, size."""
    return f"{path}  frames={frames}  bytes={path.stat().st_size}"


def main(argv: list[str] | None = None) -> int:
    """Render the sample clip, its truth, and the stills into --out."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).resolve().parent,
        help="output folder (default: the script's folder)",
    )
    parser.add_argument("--frames", type=int, default=DEFAULT_FRAMES)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    out: Path = args.out
    video = out / f"{CLIP_NAME}.mp4"
    rows = render_clip(video, args.frames, args.seed)
    write_jsonl(out / f"{CLIP_NAME}.truth.jsonl", rows)
    stills = render_images(out)
    write_jsonl(out / "images.truth.jsonl", stills)
    print(_summary(video, len(rows)))
    print(_summary(out / f"{CLIP_NAME}.truth.jsonl", len(rows)))
    for row in stills:
        print(_summary(out / row["file"], 1))
    print(_summary(out / "images.truth.jsonl", len(stills)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
