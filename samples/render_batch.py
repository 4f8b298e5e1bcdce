"""Render clips for batch runs: many short flights, or one long one cut in many GOPs.

The frames are `render.py`'s (a red obstacle approaching over textured ground, with clutter,
drift and shake from the seed); what this script varies is what batch runs care about: how
many files, how long, at what size, and how the encoder lays out keyframes and B-frames
(`--keyint`, `--bframes`), since a piece of a split video starts with a seek to a keyframe.
Deterministic for a seed (libx264 single-threaded).

Usage:
    python samples/render_batch.py OUT_DIR --clips 20 --frames 60          # 20 short clips
    python samples/render_batch.py OUT_DIR --clips 1 --frames 1800 --keyint 60 --name long
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from fractions import Fraction
from pathlib import Path

import av
import cv2

_HERE = Path(__file__).resolve().parent


def _render_module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("render", _HERE / "render.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("render", module)
    spec.loader.exec_module(module)
    return module


def render_clip(path: Path, frames: int, seed: int, keyint: int = 30, bframes: int = 2,
                scale: float = 1.0) -> Path:
    """One H.264 MP4 of `frames` frames from `render.py`'s scene for `seed`."""
    render = _render_module()
    scene, plans = render.build_scene(seed), render.plan_clip(frames, seed)
    width = round(render.WIDTH * scale) // 2 * 2
    height = round(render.HEIGHT * scale) // 2 * 2
    # x264's own settings go through `x264-params`: libx264 has no `keyint` or `bframes`
    # AVOption, and PyAV drops unknown options without a word (clips rendered before this
    # had x264's default of a keyframe every 250 frames).
    x264 = f"keyint={keyint}:min-keyint={max(1, keyint // 2)}:bframes={bframes}:log-level=error"
    options = {"preset": "veryfast", "crf": "20", "threads": "1", "x264-params": x264}
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=render.FPS, options=options)
        context = stream.codec_context
        context.width, context.height, context.pix_fmt = width, height, "yuv420p"
        context.thread_count = 1
        for index, plan in enumerate(plans):
            image = render.render_frame(scene, index, plan)
            if scale != 1.0:
                image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
            frame = av.VideoFrame.from_ndarray(image, format="bgr24")
            frame.pts, frame.time_base = index, Fraction(1, render.FPS)
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--clips", type=int, default=20)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--seed", type=int, default=500, help="first seed; clip i uses seed+i")
    parser.add_argument("--keyint", type=int, default=30)
    parser.add_argument("--bframes", type=int, default=2)
    parser.add_argument("--scale", type=float, default=1.0)
    parser.add_argument("--name", default="flight")
    args = parser.parse_args(argv)
    for i in range(args.clips):
        name = f"{args.name}-{i:03d}.mp4" if args.clips > 1 else f"{args.name}.mp4"
        path = render_clip(args.out / name, args.frames, args.seed + i, args.keyint,
                           args.bframes, args.scale)
        print(f"{path}  frames={args.frames}  bytes={path.stat().st_size}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
