"""Render clips of several red obstacles moving at once, with ground truth per object.

Built on samples/render.py (same camera, background, clutter, shake and red texture), two
kinds of scene, each from a seed:

- ``crossing``: three to five obstacles of random size and shape at 2 to 5 m, moving across
  the view at constant velocities; at least one pair crosses (the nearer one passes in front
  of the farther one), all pass behind a foreground pillar of another colour, some enter and
  leave the frame. Tests of ``track`` count id switches and MOTA against the truth.
- ``approach``: one or two obstacles flying at the camera at a known constant speed (0.5 to
  2 m/s), seen from about 6.5 s before contact; the truth carries the true time to contact
  ``z / speed``.

The truth of a frame lists every object with some of its pixels visible: its id, the box and
centre of its visible pixels, the share visible, distance, speed and time to contact.
Objects are drawn far to near; the pillar is nearest.

Usage: ``python samples/render_tracks.py [--out DIR] [--kind crossing|approach]
[--seed S] [--frames N]``; without --kind it renders the two shipped samples,
``tracks-crossing.mp4`` and ``tracks-approach.mp4`` with their ``.truth.jsonl``.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import render

WIDTH, HEIGHT, FPS = render.WIDTH, render.HEIGHT, render.FPS
FOCAL_PX = render.FOCAL_PX
CX, CY = render.PRINCIPAL
#: A pixel counts as the object's when more than half of it is covered.
VISIBLE_ALPHA = 0.5
#: An object is in the truth of a frame when at least this many of its pixels are visible;
#: its `visible` share tells how much of it (the scores treat under half as optional).
MIN_VISIBLE_PX = 20
SHIPPED = {"crossing": 7, "approach": 8}
DEFAULT_FRAMES = {"crossing": 300, "approach": 240}

Triple = tuple[int, int, int]


@dataclass(frozen=True)
class Mover:
    """One obstacle moving at constant velocity in camera coordinates (metres, Z forward)."""

    track: int
    shape: str  # "rectangle" | "disc"
    width_m: float
    height_m: float
    start: tuple[float, float, float]  # position at first_frame
    velocity_m_s: tuple[float, float, float]
    first_frame: int
    last_frame: int
    hsv: Triple

    def position(self, frame: int) -> tuple[float, float, float]:
        dt = (frame - self.first_frame) / FPS
        return tuple(p + v * dt for p, v in zip(self.start, self.velocity_m_s,  # type: ignore
                                                 strict=True))


@dataclass(frozen=True)
class Pillar:
    """A foreground pillar (not red) that hides what passes behind it."""

    u_px: float
    width_px: float
    top_px: float
    hsv: Triple
    drift_px: float  # per frame


@dataclass(frozen=True)
class Plan:
    kind: str
    seed: int
    frames: int
    movers: tuple[Mover, ...]
    pillar: Pillar | None


def _red(rng: np.random.Generator) -> Triple:
    """A red inside the detector's band (hue 176..179 or 0..3), saturated and lit."""
    hue = int(rng.choice([177, 178, 179, 0, 1, 2]))
    return hue, int(rng.integers(175, 236)), int(rng.integers(150, 226))


def _size(rng: np.random.Generator) -> tuple[str, float, float]:
    if rng.random() < 0.35:
        d = float(rng.uniform(0.22, 0.4))
        return "disc", d, d
    w = float(rng.uniform(0.2, 0.45))
    return "rectangle", w, float(w * rng.uniform(0.55, 1.3))


def _x_m(u_px: float, z_m: float) -> float:
    return (u_px - CX) * z_m / FOCAL_PX


def _y_m(v_px: float, z_m: float) -> float:
    return (v_px - CY) * z_m / FOCAL_PX


def plan_crossing(seed: int, frames: int) -> Plan:
    """A crossing pair, one to three other movers, and a pillar."""
    rng = np.random.default_rng([seed, 10])
    movers: list[Mover] = []
    meet = int(rng.integers(frames // 4, 3 * frames // 4))
    meet_u, meet_v = float(rng.uniform(420, 860)), float(rng.uniform(230, 490))
    z_near = float(rng.uniform(2.0, 3.0))
    z_far = z_near + float(rng.uniform(1.0, 2.0))
    for k, (z, sign) in enumerate(((z_near, 1.0), (z_far, -1.0))):
        speed_px = float(rng.uniform(6.0, 13.0)) * sign  # px per frame at the meeting
        drift_px = float(rng.uniform(-1.2, 1.2))
        vx, vy = speed_px * FPS * z / FOCAL_PX, drift_px * FPS * z / FOCAL_PX
        shape, w, h = _size(rng)
        first = max(0, meet - int(rng.integers(60, 110)))
        start = (_x_m(meet_u, z) - vx * (meet - first) / FPS,
                 _y_m(meet_v + 4.0 * k, z) - vy * (meet - first) / FPS, z)
        movers.append(Mover(k + 1, shape, w, h, start, (vx, vy, 0.0), first,
                            min(frames - 1, meet + int(rng.integers(60, 110))), _red(rng)))
    for k in range(int(rng.integers(1, 4))):
        z = float(rng.uniform(2.0, 5.0))
        first = int(rng.integers(0, frames // 2))
        u0, v0 = float(rng.uniform(150, 1130)), float(rng.uniform(120, 600))
        speed = float(rng.uniform(2.0, 9.0))
        heading = float(rng.uniform(0, 2 * math.pi))
        vx = speed * math.cos(heading) * FPS * z / FOCAL_PX
        vy = 0.4 * speed * math.sin(heading) * FPS * z / FOCAL_PX
        vz = float(rng.uniform(-0.3, 0.2))
        shape, w, h = _size(rng)
        movers.append(Mover(k + 3, shape, w, h, (_x_m(u0, z), _y_m(v0, z), z), (vx, vy, vz),
                            first, min(frames - 1, first + int(rng.integers(90, 200))),
                            _red(rng)))
    pillar = Pillar(float(rng.uniform(300, 980)), float(rng.uniform(60, 120)),
                    float(rng.choice([0.0, rng.uniform(60, 200)])),
                    tuple(int(c) for c in rng.choice([(105, 60, 120), (20, 70, 110),  # type: ignore
                                                      (0, 0, 140), (60, 50, 90)])),
                    float(rng.uniform(-1.5, 1.5)))
    return Plan("crossing", seed, frames, tuple(movers), pillar)


def plan_approach(seed: int, frames: int) -> Plan:
    """One or two obstacles approaching at constant speeds of 0.5 to 2 m/s."""
    rng = np.random.default_rng([seed, 20])
    movers = []
    for k in range(int(rng.integers(1, 3))):
        speed = float(rng.uniform(0.5, 2.0))
        ttc0 = float(rng.uniform(6.0, 7.0))
        z0 = speed * ttc0
        shape, w, h = _size(rng)
        first = int(rng.integers(0, 20)) + 40 * k
        ttc_end = float(rng.uniform(0.5, 0.8))
        last = min(frames - 1, first + int((ttc0 - ttc_end) * FPS))
        # Aim at a point near the optical axis so the object stays in view as it grows.
        end_u, end_v = CX + float(rng.uniform(-150, 150)), CY + float(rng.uniform(-80, 80))
        z_end = speed * ttc_end
        start_u, start_v = CX + float(rng.uniform(-250, 250)), CY + float(rng.uniform(-150, 150))
        x0, y0 = _x_m(start_u, z0), _y_m(start_v, z0)
        x1, y1 = _x_m(end_u, z_end), _y_m(end_v, z_end)
        duration = (last - first) / FPS
        velocity = ((x1 - x0) / duration, (y1 - y0) / duration, -speed)
        movers.append(Mover(k + 1, shape, w, h, (x0, y0, z0), velocity, first, last, _red(rng)))
    return Plan("approach", seed, frames, tuple(movers), None)


def projection(mover: Mover, frame: int, shake: tuple[float, float]) -> render.Projection:
    """The mover's image in this frame, through samples/render.py's camera."""
    x, y, z = mover.position(frame)
    obstacle = render.Obstacle(f"m{mover.track}", mover.shape, mover.width_m * 100,
                               mover.height_m * 100, mover.width_m * mover.height_m * 1e4,
                               z, z)
    return render.project(render.Pose(obstacle, x, y, z), shake)


def _clip_roi(p: render.Projection) -> tuple[int, int, int, int] | None:
    """The projection's pixel box (one pixel margin) clipped to the frame."""
    bx, by, bw, bh = render.pixel_bbox(p)
    x0, y0 = max(0, bx - 1), max(0, by - 1)
    x1, y1 = min(WIDTH, bx + bw + 1), min(HEIGHT, by + bh + 1)
    return None if x1 <= x0 or y1 <= y0 else (x0, y0, x1 - x0, y1 - y0)


def _full_area_px(p: render.Projection) -> float:
    if p.pose.obstacle.shape == "disc":
        return math.pi * p.half_w * p.half_h
    return 4.0 * p.half_w * p.half_h


def _pillar_alpha(pillar: Pillar, frame: int, shake: tuple[float, float]) -> np.ndarray:
    """Full-frame coverage of the pillar, anti-aliased."""
    u = pillar.u_px + pillar.drift_px * frame + shake[0]
    half = pillar.width_px / 2
    corners = np.array([[u - half, pillar.top_px - 20], [u + half, pillar.top_px - 20],
                        [u + half + 6, HEIGHT + 20], [u - half + 6, HEIGHT + 20]])
    mask = np.zeros((HEIGHT, WIDTH), np.uint8)
    cv2.fillPoly(mask, [render._fixed(corners)], 255, cv2.LINE_AA, render.SHIFT)
    return mask.astype(np.float32) / 255.0


def _draw_pillar(img: np.ndarray, alpha: np.ndarray, pillar: Pillar,
                 rng: np.random.Generator) -> None:
    ys = np.linspace(0.9, 1.1, HEIGHT, dtype=np.float32)[:, None, None]
    grain = 1.0 + 0.04 * render.value_noise(rng, (HEIGHT, WIDTH // 4), 20, octaves=2)
    columns = np.flatnonzero(alpha.any(axis=0))
    if columns.size == 0:
        return
    # Blend only the columns the pillar covers: elsewhere the blend gives back img exactly.
    cols = slice(int(columns[0]), int(columns[-1]) + 1)
    colour = np.float32(render.hsv_to_bgr(pillar.hsv)) * ys
    colour = colour * cv2.resize(grain, (WIDTH, HEIGHT))[:, cols, None]
    a = alpha[:, cols, None]
    img[:, cols] = np.clip(img[:, cols] * (1.0 - a) + colour * a + 0.5, 0, 255).astype(np.uint8)


def _draw_mover(img: np.ndarray, p: render.Projection, roi: tuple[int, int, int, int],
                hsv: Triple, rng: np.random.Generator) -> np.ndarray:
    """Blend one obstacle into img over roi; its coverage there (0..1)."""
    x, y, w, h = roi
    alpha = render.obstacle_coverage(p, roi)
    base = np.float32(render.hsv_to_bgr(render.RED_HSV))
    tint = np.float32(render.hsv_to_bgr(hsv)) / np.maximum(base, 1.0)
    texture = render.obstacle_texture(rng, (h, w)) * tint
    patch = img[y : y + h, x : x + w].astype(np.float32)
    a = alpha[..., None]
    img[y : y + h, x : x + w] = np.clip(patch * (1.0 - a) + texture * a + 0.5, 0, 255)
    return alpha


def render_frame(plan: Plan, scene: render.Scene, frame: int,
                 shake: tuple[float, float]) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """One frame (BGR) and the truth of the objects visible in it."""
    img = render.render_frame(scene, frame, render.FramePlan(shake, None))
    rng = np.random.default_rng([plan.seed, 30, frame])
    live = [m for m in plan.movers if m.first_frame <= frame <= m.last_frame]
    drawn = []
    for mover in sorted(live, key=lambda m: -m.position(frame)[2]):  # far to near
        p = projection(mover, frame, shake)
        roi = _clip_roi(p)
        if roi is None or p.pose.z_m <= 0.05:
            continue
        drawn.append((mover, p, roi, _draw_mover(img, p, roi, mover.hsv, rng)))
    cover = np.zeros((HEIGHT, WIDTH), np.float32)
    if plan.pillar is not None:
        cover = _pillar_alpha(plan.pillar, frame, shake)
        _draw_pillar(img, cover, plan.pillar, rng)
    truth = []
    for mover, p, roi, alpha in reversed(drawn):  # near to far: what is in front hides
        x, y, w, h = roi
        visible = alpha * (1.0 - cover[y : y + h, x : x + w])
        cover[y : y + h, x : x + w] = np.maximum(cover[y : y + h, x : x + w], alpha)
        pixels = visible > VISIBLE_ALPHA
        share = float(pixels.sum()) / max(_full_area_px(p), 1.0)
        if pixels.sum() < MIN_VISIBLE_PX:
            continue
        ys, xs = np.nonzero(pixels)
        speed = -mover.velocity_m_s[2]
        truth.append({
            "id": mover.track, "shape": mover.shape,
            "bbox": [int(x + xs.min()), int(y + ys.min()), int(xs.max() - xs.min() + 1),
                     int(ys.max() - ys.min() + 1)],
            "center": [round(float(x + xs.mean()), 2), round(float(y + ys.mean()), 2)],
            "visible": round(min(share, 1.0), 3),
            "width_m": round(mover.width_m, 4),
            "distance_m": round(p.pose.z_m, 4),
            "speed_m_s": round(speed, 4),
            "ttc_s": round(p.pose.z_m / speed, 4) if speed > 0 else None,
        })
    truth.sort(key=lambda o: o["id"])
    return img, truth


def plan_swarm(seed: int, frames: int, count: int = 10) -> Plan:
    """`count` obstacles in view at once, drifting slowly (for benchmarks: many tracks)."""
    rng = np.random.default_rng([seed, 50])
    movers = []
    for k in range(count):
        z = float(rng.uniform(2.0, 5.0))
        column, row = k % 5, k // 5
        u0 = 160 + 240 * column + float(rng.uniform(-40, 40))
        v0 = 200 + 300 * row + float(rng.uniform(-40, 40))
        vx, vy = (float(rng.uniform(-1.5, 1.5)) * FPS * z / FOCAL_PX for _ in range(2))
        shape, w, h = _size(rng)
        movers.append(Mover(k + 1, shape, w, h, (_x_m(u0, z), _y_m(v0, z), z),
                            (vx, vy, float(rng.uniform(-0.2, 0.0))), 0, frames - 1, _red(rng)))
    return Plan("swarm", seed, frames, tuple(movers), None)


def make_plan(kind: str, seed: int, frames: int | None = None) -> Plan:
    n = frames or DEFAULT_FRAMES[kind]
    return plan_crossing(seed, n) if kind == "crossing" else plan_approach(seed, n)


def render_clip(path: Path, plan: Plan) -> list[dict[str, Any]]:
    """Encode the plan's clip to `path` (H.264 mp4); one truth row per frame."""
    scene = render.build_scene(plan.seed)
    shake = render._shake_track(np.random.default_rng([plan.seed, 40]), plan.frames)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    with av.open(str(path), mode="w", format="mp4",
                 options={"movflags": "+faststart"}) as container:
        stream = container.add_stream("libx264", rate=FPS, options=render.X264_OPTIONS)
        ctx = stream.codec_context
        ctx.width, ctx.height, ctx.pix_fmt = WIDTH, HEIGHT, "yuv420p"
        ctx.thread_count = 1
        for i in range(plan.frames):
            jitter = (float(shake[i][0]), float(shake[i][1]))
            img, truth = render_frame(plan, scene, i, jitter)
            frame = av.VideoFrame.from_ndarray(img, format="bgr24")
            frame.pts, frame.time_base = i, Fraction(1, FPS)
            container.mux(stream.encode(frame))
            rows.append({"frame": i, "t": round(i / FPS, 6), "objects": truth})
        container.mux(stream.encode(None))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    parser.add_argument("--kind", choices=sorted(SHIPPED))
    parser.add_argument("--seed", type=int)
    parser.add_argument("--frames", type=int)
    args = parser.parse_args(argv)
    jobs = [(args.kind, args.seed if args.seed is not None else SHIPPED[args.kind])] \
        if args.kind else list(SHIPPED.items())
    for kind, seed in jobs:
        name = f"tracks-{kind}" if seed == SHIPPED[kind] else f"tracks-{kind}-{seed}"
        video = args.out / f"{name}.mp4"
        rows = render_clip(video, make_plan(kind, seed, args.frames))
        render.write_jsonl(args.out / f"{name}.truth.jsonl", rows)
        print(f"{video}  frames={len(rows)}  bytes={video.stat().st_size}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
