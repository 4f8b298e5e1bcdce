"""Render red-obstacle field scenes: casts, haze, exposure, blur, distance and compression.

Each condition is a short 1280x720 H.264 clip of approaches separated by frames with no
obstacle in view, over a varied background (plaster, concrete, grass and sky, wood floors)
with near-red clutter (orange, pink, skin, brick, brown wood) and clutter of other colours.
The camera's light and optics are applied to the whole picture after it is drawn, in linear
light: a colour cast multiplies the channels, haze blends towards an airlight (thicker towards
one side of the frame, bluish to warm), exposure
scales and clips, sensor noise grows with the signal, motion blur smears along a line.

Geometry, projection, truth fields and the obstacle's drawing come from samples/render.py
(imported, not copied), so a field frame's truth means what the sample clip's truth means.
Every random choice comes from ``numpy.random.default_rng`` seeded with (seed, condition),
and libx264 runs single-threaded, so a seed always renders the same clip on one machine.

Usage: ``python samples/render_field.py [--out DIR] [--seed S] [--frames N]`` writes one
clip per condition into DIR (default samples/field) and DIR/truth.jsonl, one row a frame.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import render  # samples/ is a folder of scripts, not a package

WIDTH, HEIGHT, FPS = render.WIDTH, render.HEIGHT, render.FPS
FOLDER_NAME = "field"
TRUTH_NAME = "truth.jsonl"
#: The shipped clips' seed; the benchmark tunes on others and holds others out.
SHIPPED_SEED = 7
SHIPPED_FRAMES = 26
SEGMENT_FRAMES, GAP_FRAMES = 12, 6
EDGE_MARGIN_PX = 24.0  # obstacles stay this far inside the frame
CLUTTER_MARGIN_PX = 14.0  # clutter keeps this far from the obstacle and from each other
HAZE_SPREAD = 0.25  # haze varies across the frame by up to this share of its level

Row = dict[str, Any]
Triple = tuple[int, int, int]


@dataclass(frozen=True)
class Condition:
    """How the camera sees one kind of field scene.

    Ranges are (low, high) drawn once per clip unless said otherwise; gains are linear-light
    multipliers of B, G and R relative to daylight.
    """

    name: str
    radius_px: tuple[float, float] = (14.0, 110.0)  # obstacle's enclosing radius over a pass
    gains_bgr: tuple[tuple[float, float], ...] = ((1.0, 1.0),) * 3
    exposure: tuple[float, float] = (0.9, 1.1)
    drift: float = 0.0  # exposure swings by this factor (log2 stops) over a few seconds
    haze: tuple[float, float] = (0.0, 0.0)  # share of airlight, 0 clear .. 1 only haze
    noise: float = 0.6  # sensor noise scale (1: a small sensor at its base ISO)
    blur_px: tuple[float, float] = (0.0, 0.0)  # motion-blur length per frame
    crf: tuple[int, int] = (20, 24)


CONDITIONS = (
    Condition("normal"),
    Condition("blue-cast", gains_bgr=((1.35, 1.7), (1.0, 1.1), (0.55, 0.7))),
    Condition("warm-tungsten", gains_bgr=((0.35, 0.5), (0.75, 0.85), (1.2, 1.35))),
    Condition("haze", haze=(0.45, 0.65), exposure=(0.9, 1.0)),
    Condition("dark", exposure=(0.12, 0.2), noise=1.2),
    Condition("bright", exposure=(1.8, 2.6), noise=1.0),
    Condition("exposure-drift", exposure=(0.5, 0.8), drift=2.5, noise=1.5),
    Condition("motion-blur", blur_px=(6.0, 22.0)),
    Condition("far", radius_px=(4.0, 12.0)),
    Condition("far-crf", radius_px=(5.0, 30.0), crf=(30, 36), noise=1.0),
)
CONDITION_BY_NAME = {c.name: c for c in CONDITIONS}

# OpenCV HSV ranges (H 0..179) of the near-red clutter and of the other colours.
NEAR_RED = {
    "orange": ((10, 16), (185, 240), (200, 250)),
    "pink": ((163, 175), (45, 105), (215, 250)),
    "skin": ((7, 13), (70, 130), (150, 225)),
    "brick": ((5, 10), (110, 170), (100, 150)),
    "brown-wood": ((8, 15), (110, 170), (70, 130)),
}
OTHER = {
    "yellow": ((22, 32), (150, 230), (200, 245)),
    "green": ((45, 80), (120, 220), (110, 200)),
    "blue": ((100, 120), (140, 230), (120, 220)),
    "magenta": ((140, 160), (140, 210), (150, 220)),
    "white": ((0, 179), (0, 12), (225, 250)),
    "dark": ((0, 179), (0, 20), (35, 70)),
}
# The obstacle's paint: a saturated red, never the exact sample-clip red.
OBSTACLE_HUES = (176, 177, 178, 179, 0, 1, 2)
OBSTACLE_SV = ((185, 235), (150, 215))
# Background families: (upper HSV, lower HSV, horizon share of the height).
BACKGROUNDS = {
    "plaster": ((18, 40, 195), (20, 8, 150), 0.6),
    "concrete": ((100, 10, 170), (30, 12, 120), 0.55),
    "outdoor": ((105, 60, 225), (50, 110, 120), 0.45),
    "wood-floor": ((25, 25, 205), (12, 120, 120), 0.5),
    "shade": ((95, 18, 140), (70, 30, 95), 0.5),
}


@dataclass(frozen=True)
class Patch:
    """A clutter item: shape, colour and texture at a fixed place in the scene."""

    kind: str  # "rect" | "disc" | "tri"
    family: str
    hsv: Triple
    centre: tuple[float, float]
    size: tuple[float, float]
    angle_deg: float

    def extent(self) -> tuple[float, float, float, float]:
        """A box holding the item however it is turned."""
        half = math.hypot(*self.size) / 2.0 if self.kind == "rect" else self.size[0] / 2.0
        return (self.centre[0] - half, self.centre[1] - half,
                self.centre[0] + half, self.centre[1] + half)


@dataclass(frozen=True)
class Light:
    """What the camera does to one clip (drawn from its Condition)."""

    gains_bgr: np.ndarray
    exposure: float
    drift: float
    drift_period_frames: float
    drift_phase: float
    haze: float
    airlight_bgr: np.ndarray
    noise: float
    blur_px: tuple[float, float]
    crf: int
    #: Haze share per pixel (HEIGHT, WIDTH) when it varies across the frame, else None.
    haze_map: np.ndarray | None = None


@dataclass(frozen=True)
class FieldPlan:
    """One frame: the camera shake, the obstacle's projection (or None) and its paint."""

    shake: tuple[float, float]
    projection: render.Projection | None
    paint_hsv: Triple


# --------------------------------------------------------------------------- planning


def _uniform(rng: np.random.Generator, span: Sequence[float]) -> float:
    return float(rng.uniform(span[0], span[1]))


def _radius_m(obstacle: render.Obstacle) -> float:
    """Enclosing-circle radius of the obstacle in metres."""
    return math.hypot(obstacle.width_cm, obstacle.height_cm) / 200.0 if (
        obstacle.shape == "rectangle") else obstacle.width_cm / 200.0


def _shake(rng: np.random.Generator, frames: int) -> np.ndarray:
    """Smoothed hand-held jitter of up to about a pixel, shape (frames, 2)."""
    track = np.zeros((frames, 2))
    for i in range(1, frames):
        track[i] = 0.7 * track[i - 1] + 0.3 * rng.normal(0.0, 0.8, 2)
    return np.clip(track, -1.2, 1.2)


def _segment(rng: np.random.Generator, condition: Condition, frames: int,
             obstacle: render.Obstacle) -> list[render.Pose]:
    """An approach whose enclosing radius grows across the condition's range."""
    lo, hi = condition.radius_px
    r0 = _uniform(rng, (lo, lo + 0.35 * (hi - lo)))
    r1 = _uniform(rng, (lo + 0.6 * (hi - lo), hi))
    z0, z1 = (render.FOCAL_PX * _radius_m(obstacle) / r for r in (r0, r1))
    # Where the obstacle sits on screen, as a share of the usable half-width and height.
    sx, sy = _uniform(rng, (-0.55, 0.55)), _uniform(rng, (-0.45, 0.45))
    poses = []
    for s in np.linspace(0.0, 1.0, frames):
        z = z0 + (z1 - z0) * s
        half_w = render.FOCAL_PX * obstacle.width_cm / 200.0 / z
        half_h = render.FOCAL_PX * obstacle.height_cm / 200.0 / z
        room_x = max(0.0, WIDTH / 2.0 - EDGE_MARGIN_PX - half_w)
        room_y = max(0.0, HEIGHT / 2.0 - EDGE_MARGIN_PX - half_h)
        u, v = sx * room_x, sy * room_y
        poses.append(render.Pose(obstacle, u * z / render.FOCAL_PX, v * z / render.FOCAL_PX,
                                 float(z)))
    return poses


def plan_frames(rng: np.random.Generator, condition: Condition, frames: int) -> list[FieldPlan]:
    """Gap, approach, gap, approach ... (obstacles in a seeded order), then a final gap."""
    poses: list[render.Pose | None] = []
    paints: list[Triple] = []
    order = rng.permutation(len(render.OBSTACLES))
    k = 0
    while len(poses) + GAP_FRAMES + SEGMENT_FRAMES + 2 <= frames:
        poses += [None] * GAP_FRAMES
        obstacle = render.OBSTACLES[int(order[k % len(order)])]
        poses += _segment(rng, condition, SEGMENT_FRAMES, obstacle)
        paint = (int(rng.choice(OBSTACLE_HUES)), int(rng.integers(*OBSTACLE_SV[0])),
                 int(rng.integers(*OBSTACLE_SV[1])))
        paints += [paint] * (GAP_FRAMES + SEGMENT_FRAMES)
        k += 1
    tail = frames - len(poses)
    poses += [None] * tail
    paints += [paints[-1] if paints else (0, 210, 200)] * tail
    plans = []
    for pose, paint, (dx, dy) in zip(poses, paints, _shake(rng, frames), strict=True):
        shake = (float(dx), float(dy))
        plans.append(FieldPlan(shake, render.project(pose, shake) if pose else None, paint))
    return plans


def _swept_box(plans: Sequence[FieldPlan]) -> list[tuple[float, float, float, float]]:
    """Boxes the obstacle covers in any frame, grown by the clutter margin."""
    boxes = []
    for plan in plans:
        if plan.projection is not None:
            x0, y0, x1, y1 = render.projection_box(plan.projection)
            m = CLUTTER_MARGIN_PX
            boxes.append((x0 - m, y0 - m, x1 + m, y1 + m))
    return boxes


def _pick_colour(rng: np.random.Generator, palette: dict[str, Any]) -> tuple[str, Triple]:
    family = str(rng.choice(sorted(palette)))
    (h0, h1), (s0, s1), (v0, v1) = palette[family]
    hue = int(rng.integers(h0, h1 + 1)) % 180
    return family, (hue, int(rng.integers(s0, s1 + 1)), int(rng.integers(v0, v1 + 1)))


def place_clutter(rng: np.random.Generator, plans: Sequence[FieldPlan]) -> list[Patch]:
    """Up to a dozen items, most near-red, clear of the obstacle's path and of each other."""
    taken = _swept_box(plans)
    patches: list[Patch] = []
    frame = (4.0, 4.0, WIDTH - 5.0, HEIGHT - 5.0)
    for attempt in range(400):
        if len(patches) >= 12:
            break
        palette = NEAR_RED if attempt % 3 != 2 else OTHER
        family, hsv = _pick_colour(rng, palette)
        kind = str(rng.choice(["rect", "rect", "disc", "tri"]))
        w = _uniform(rng, (30.0, 220.0))
        size = (w, w * _uniform(rng, (0.4, 1.0)) if kind == "rect" else w)
        centre = (_uniform(rng, (0.0, WIDTH)), _uniform(rng, (0.0, HEIGHT)))
        patch = Patch(kind, family, hsv, centre, size, _uniform(rng, (-30.0, 30.0)))
        box = patch.extent()
        if not render._inside(box, frame):
            continue
        if any(render._overlaps(box, other, CLUTTER_MARGIN_PX) for other in taken):
            continue
        taken.append(box)
        patches.append(patch)
    return patches


def draw_light(rng: np.random.Generator, condition: Condition) -> Light:
    """The clip's light and camera settings, drawn from the condition's ranges."""
    gains = np.array([_uniform(rng, span) for span in condition.gains_bgr], np.float32)
    airlight = np.float32([0.85, 0.85, 0.85]) * np.float32(
        [_uniform(rng, (0.97, 1.08)), 1.0, _uniform(rng, (0.92, 1.0))])
    return Light(
        gains_bgr=gains,
        exposure=_uniform(rng, condition.exposure),
        drift=condition.drift,
        drift_period_frames=_uniform(rng, (40.0, 90.0)),
        drift_phase=_uniform(rng, (0.0, 2.0 * math.pi)),
        haze=_uniform(rng, condition.haze),
        airlight_bgr=airlight,
        noise=condition.noise,
        blur_px=condition.blur_px,
        crf=int(rng.integers(condition.crf[0], condition.crf[1] + 1)),
    )


#: How a hazy clip's haze lies over the scene: "varied" (the clips' own: thicker towards one
#: side, an airlight from bluish to warm), and for the haze-level benchmark the parts of it
#: alone: "flat-gray" (one level, a neutral airlight: colours washed towards gray), "colour"
#: (one level, the varied airlight) and "gradient" (the varied level, a neutral airlight).
HAZE_KINDS = ("varied", "flat-gray", "colour", "gradient")


def vary_haze(rng: np.random.Generator, light: Light, kind: str = "varied") -> Light:
    """Haze as it is outdoors: thicker towards the far side of the frame (the horizon, a
    street's end), by up to `HAZE_SPREAD` of the clip's level either way along a random
    direction, and an airlight from bluish (daylight scattered by fine haze) to warm (smog,
    low sun), so the per-frame level and colour the stages see is never one flat veil.
    `kind` (HAZE_KINDS) keeps only one of the two, or neither; the draws are the same."""
    if kind not in HAZE_KINDS:
        raise ValueError(f"haze kind {kind!r}: one of {', '.join(HAZE_KINDS)}")
    angle = _uniform(rng, (0.0, 2.0 * math.pi))
    spread = _uniform(rng, (0.3, 1.0)) * HAZE_SPREAD
    ys, xs = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    # -1 .. 1 along the direction, over the frame's half-diagonal.
    along = ((xs - WIDTH / 2.0) * math.cos(angle) + (ys - HEIGHT / 2.0) * math.sin(angle)) / (
        math.hypot(WIDTH, HEIGHT) / 2.0)
    haze_map = np.clip(light.haze * (1.0 + spread * along), 0.05, 0.9).astype(np.float32)
    warmth = _uniform(rng, (-1.0, 1.0))  # -1 bluish, +1 warm
    level = _uniform(rng, (0.8, 0.92))
    airlight = np.float32([level * (1.0 - 0.07 * warmth), level * (1.0 + 0.01 * warmth),
                           level * (1.0 + 0.07 * warmth)])
    if kind in ("flat-gray", "gradient"):
        airlight = np.full(3, level, np.float32)
    return replace(light, haze_map=None if kind in ("flat-gray", "colour") else haze_map,
                   airlight_bgr=airlight)


# --------------------------------------------------------------------------- drawing


def make_background(rng: np.random.Generator, family: str) -> np.ndarray:
    """An upper and a lower surface, textured in brightness only (padded like render's)."""
    upper, lower, horizon_share = BACKGROUNDS[family]
    h, w = HEIGHT + 2 * render.PAD, WIDTH + 2 * render.PAD
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    tilt = _uniform(rng, (-0.08, 0.08))
    horizon = horizon_share * h + tilt * (xs - w / 2.0) + 10.0 * np.sin(xs / w * math.pi)
    top = ys < horizon
    base = np.where(top[..., None], np.float32(render.hsv_to_bgr(upper)),
                    np.float32(render.hsv_to_bgr(lower)))
    texture = 0.09 * render.value_noise(rng, (h, w), 5)
    grain = render.value_noise(rng, (h, w), 70, octaves=2)
    streaks = cv2.resize(render.value_noise(rng, (h, w // 10), 40, octaves=2), (w, h))
    texture += np.where(top, 0.03 * grain, 0.07 * streaks)
    cx, cy = _uniform(rng, (0.1, 0.9)) * w, _uniform(rng, (0.0, 0.4)) * h
    light = 1.05 - 0.25 * np.hypot((xs - cx) / w, (ys - cy) / h)
    return np.clip(base * (light * (1.0 + texture))[..., None], 0, 255).astype(np.uint8)


def _patch_texture(rng: np.random.Generator, family: str, shape: tuple[int, int]) -> np.ndarray:
    """Brightness texture of a patch: mortar for brick, grain for wood, mottling for skin."""
    h, w = shape
    tex = 1.0 + 0.05 * render.value_noise(rng, shape, 3, octaves=2)
    if family == "brick":
        ys, xs = np.mgrid[0:h, 0:w]
        course = _uniform(rng, (9.0, 16.0))
        row = (ys // course).astype(int)
        joint = ((ys % course) < 2) | (((xs + (row % 2) * course) % (2.2 * course)) < 2)
        per_brick = 1.0 + 0.12 * rng.standard_normal((int(h / course) + 2, 64))
        brick_id = ((xs + (row % 2) * course) // (2.2 * course)).astype(int) % 64
        tex = tex * per_brick[row, brick_id]
        tex = np.where(joint, 1.6, tex)  # pale mortar
    elif family == "brown-wood":
        streaks = cv2.resize(render.value_noise(rng, (max(2, h // 12), w), 30, octaves=2), (w, h))
        tex = tex + 0.15 * streaks
    elif family == "skin":
        tex = tex + 0.06 * render.value_noise(rng, shape, 12, octaves=2)
    return tex.astype(np.float32)


def draw_patches(img: np.ndarray, patches: Sequence[Patch], rng: np.random.Generator,
                 offset: tuple[float, float]) -> None:
    """Draw every clutter item, textured and anti-aliased, shifted by `offset` (px)."""
    height, width = img.shape[:2]
    for index, patch in enumerate(patches):
        x0, y0, x1, y1 = (int(v) for v in patch.extent())
        x0, y0 = max(0, x0 + int(offset[0]) - 2), max(0, y0 + int(offset[1]) - 2)
        x1 = min(width, x1 + int(offset[0]) + 3)
        y1 = min(height, y1 + int(offset[1]) + 3)
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        centre = np.array(patch.centre) + np.array(offset) - (x0, y0)
        if patch.kind == "disc":
            cx, cy = render._fixed(centre)
            radius = round(patch.size[0] / 2.0 * (1 << render.SHIFT))
            cv2.circle(mask, (int(cx), int(cy)), radius, 255, -1, cv2.LINE_AA, render.SHIFT)
        else:
            clutter = render.Clutter(patch.kind, patch.hsv, patch.centre, patch.size)
            poly = render._clutter_polygon(clutter, centre, patch.angle_deg)
            cv2.fillPoly(mask, [render._fixed(poly)], 255, cv2.LINE_AA, render.SHIFT)
        alpha = mask[..., None].astype(np.float32) / 255.0
        texture_rng = np.random.default_rng([int(rng.integers(1 << 30)), index])
        tex = _patch_texture(texture_rng, patch.family, mask.shape)
        colour = np.float32(render.hsv_to_bgr(patch.hsv)) * tex[..., None]
        region = img[y0:y1, x0:x1].astype(np.float32)
        img[y0:y1, x0:x1] = np.clip(region * (1 - alpha) + colour * alpha + 0.5, 0, 255)


_TO_LINEAR = ((np.arange(256, dtype=np.float32) / 255.0) ** 2.2).reshape(1, 256)


def _motion_kernel(length_px: float, angle_deg: float) -> np.ndarray:
    """A normalised line of the given length and direction."""
    size = math.ceil(length_px) | 1
    kernel = np.zeros((size, size), np.float32)
    c = size // 2
    dx, dy = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    half = length_px / 2.0
    p0 = (round((c - dx * half) * 16), round((c - dy * half) * 16))
    p1 = (round((c + dx * half) * 16), round((c + dy * half) * 16))
    cv2.line(kernel, p0, p1, 1.0, 1, cv2.LINE_AA, 4)
    return kernel / kernel.sum()


def apply_camera(img: np.ndarray, light: Light, frame: int, rng: np.random.Generator) -> np.ndarray:
    """Blur, cast, haze, exposure and sensor noise, in linear light; back to 8-bit sRGB."""
    if light.blur_px[1] > 0:
        length = _uniform(rng, light.blur_px)
        img = cv2.filter2D(img, -1, _motion_kernel(length, _uniform(rng, (0.0, 180.0))),
                           borderType=cv2.BORDER_REFLECT)
    linear = cv2.LUT(img, _TO_LINEAR)
    exposure = light.exposure
    if light.drift:
        swing = math.sin(2 * math.pi * frame / light.drift_period_frames + light.drift_phase)
        exposure *= 2.0 ** (light.drift * swing / 2.0)
    linear = cv2.multiply(linear, (*(light.gains_bgr * exposure).tolist(), 0.0))
    if light.haze_map is not None:
        share = light.haze_map[..., None]
        linear = linear * (1.0 - share) + share * (light.airlight_bgr * exposure)
    elif light.haze:
        air = light.airlight_bgr * light.haze * exposure
        linear = cv2.addWeighted(linear, 1.0 - light.haze, linear, 0.0, 0.0)
        linear = cv2.add(linear, (*air.tolist(), 0.0))
    if light.noise:
        # Shot noise grows with the square root of the signal; read noise is a floor.
        sigma = cv2.sqrt(linear * 0.0004 + 0.00002) * light.noise
        linear += sigma * rng.standard_normal(linear.shape, np.float32)
    np.clip(linear, 0.0, 1.0, out=linear)
    return cv2.convertScaleAbs(cv2.pow(linear, 1.0 / 2.2), alpha=255.0)


def condition_index(condition: Condition) -> int:
    """The condition's place in CONDITIONS, by name: a variant of a condition (another haze
    level, say) draws the same scene as the condition itself."""
    return [c.name for c in CONDITIONS].index(condition.name)


def render_frames(condition: Condition, seed: int, frames: int, haze_kind: str = "varied",
                  ) -> tuple[Light, Iterator[tuple[np.ndarray, FieldPlan]]]:
    """The clip's light and a generator of (picture, plan) for each frame.

    `haze_kind` (see HAZE_KINDS) is how a hazy clip's haze is laid over the scene."""
    rng = np.random.default_rng([seed, condition_index(condition)])
    plans = plan_frames(rng, condition, frames)
    background = make_background(rng, str(rng.choice(sorted(BACKGROUNDS))))
    patches = place_clutter(rng, plans)
    light = draw_light(rng, condition)
    if light.haze:
        # Its own generator: the other conditions' clips stay as they were.
        light = vary_haze(np.random.default_rng([seed, condition_index(condition), 4]), light,
                          haze_kind)
    # Clutter is part of the scene: drawn once, it moves with the background's shake.
    draw_patches(background, patches, rng, (render.PAD, render.PAD))

    def frames_() -> Iterator[tuple[np.ndarray, FieldPlan]]:
        for i, plan in enumerate(plans):
            dx, dy = plan.shake
            shift = np.float32([[1, 0, render.PAD - dx], [0, 1, render.PAD - dy]])
            img = cv2.warpAffine(background, shift, (WIDTH, HEIGHT),
                                 flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
            if plan.projection is not None:
                render.draw_obstacle(img, plan.projection,
                                     np.random.default_rng([seed, 2, i]), plan.paint_hsv)
            yield apply_camera(img, light, i, np.random.default_rng([seed, 3, i])), plan

    return light, frames_()


def render_condition(path: Path, condition: Condition, seed: int, frames: int,
                     preset: str = "medium", haze_kind: str = "varied") -> list[Row]:
    """Encode one condition's clip to path and return its truth rows (one a frame).

    `preset` is libx264's speed preset; the benchmark renders with a faster one."""
    light, pictures = render_frames(condition, seed, frames, haze_kind)
    path.parent.mkdir(parents=True, exist_ok=True)
    options = {"preset": preset, "crf": str(light.crf), "threads": "1"}
    rows: list[Row] = []
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=FPS, options=options)
        ctx = stream.codec_context
        ctx.width, ctx.height, ctx.pix_fmt = WIDTH, HEIGHT, "yuv420p"
        ctx.thread_count = 1
        for i, (img, plan) in enumerate(pictures):
            frame = av.VideoFrame.from_ndarray(img, format="bgr24")
            frame.pts, frame.time_base = i, Fraction(1, FPS)
            container.mux(stream.encode(frame))
            truth = render.truth_fields(plan.projection)
            if plan.projection is not None:
                truth["radius_px"] = round(render.FOCAL_PX * _radius_m(
                    plan.projection.pose.obstacle) / plan.projection.pose.z_m, 2)
            rows.append({"file": path.name, "condition": condition.name, "seed": seed,
                         "crf": light.crf, "frame": i, "t": round(i / FPS, 6), **truth})
        container.mux(stream.encode(None))
    return rows


def render_field(folder: Path, seed: int = SHIPPED_SEED, frames: int = SHIPPED_FRAMES,
                 conditions: Sequence[Condition] = CONDITIONS) -> list[Row]:
    """One clip per condition in folder (``CONDITION.mp4``) and folder/truth.jsonl."""
    rows: list[Row] = []
    for condition in conditions:
        rows += render_condition(folder / f"{condition.name}.mp4", condition, seed, frames)
    render.write_jsonl(folder / TRUTH_NAME, rows)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Render the field clips and their truth into --out."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).resolve().parent / FOLDER_NAME)
    parser.add_argument("--seed", type=int, default=SHIPPED_SEED)
    parser.add_argument("--frames", type=int, default=SHIPPED_FRAMES)
    args = parser.parse_args(argv)
    rows = render_field(args.out, args.seed, args.frames)
    for name in dict.fromkeys(r["file"] for r in rows):
        path = args.out / name
        print(f"{path}  frames={sum(r['file'] == name for r in rows)}  "
              f"bytes={path.stat().st_size}")
    print(json.dumps({"rows": len(rows), "truth": str(args.out / TRUTH_NAME)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
