"""How close `ttc_s` is to the true time to contact, on rendered approaches at known speeds.

Renders (once, cached in benchmarks/out/ttc/) approach clips from `samples/render_tracks.py`
(one or two obstacles flying at the camera at 0.5 to 2 m/s, seen from 6 to 7 s before
contact) and runs a pipeline (default `red-obstacle-track`) on them in this process. Every
truth object fully in view (`visible` >= 0.99) while contact is 5 s or less away is matched
to the tracked detection overlapping it most (IoU >= 0.5), and its `ttc_s` compared with the
truth's z / speed. Prints, per set of seeds: estimates, nulls (a tracked object with
`ttc_s: null`), the relative error's median, p90, p95 and maximum, and how many estimates
are off by more than 15 % (the issue's goal is none), within 2 s of contact and 2 to 5 s.

Sets: `shipped` (seed 8, samples/tracks-approach.mp4), `tuning` (seeds 41 to 46: looked at
while choosing the estimator), `first-held-out` (seeds 301 to 306: scored once the estimator
was fixed; seed 306's failure, two obstacles merging into one blob for good, was then looked
at and fixed, so these are tuning seeds now), `held-out` (seeds 401 to 406: rendered and
scored only after that fix). `--seeds` scores other seeds.

    python benchmarks/ttc_accuracy.py [--set shipped tuning held-out] [--pipeline NAME]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from aerovis.frame import Frame
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out" / "ttc"
SETS = {"shipped": (8,), "tuning": (41, 42, 43, 44, 45, 46),
        "first-held-out": (301, 302, 303, 304, 305, 306),
        "held-out": (401, 402, 403, 404, 405, 406)}
GOAL = 0.15


def _render_module() -> Any:
    spec = importlib.util.spec_from_file_location("render_tracks",
                                                  REPO / "samples" / "render_tracks.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["render_tracks"] = module
    spec.loader.exec_module(module)
    return module


def clip_of(seed: int) -> tuple[Path, list[dict[str, Any]]]:
    """The approach clip of `seed` and its truth rows (rendered on first use)."""
    if seed == 8:
        path = REPO / "samples" / "tracks-approach.mp4"
    else:
        path = OUT / f"tracks-approach-{seed}.mp4"
        if not path.exists():
            module = _render_module()
            OUT.mkdir(parents=True, exist_ok=True)
            rows = module.render_clip(path, module.make_plan("approach", seed))
            module.render.write_jsonl(path.with_suffix(".truth.jsonl"), rows)
    lines = path.with_suffix(".truth.jsonl").read_text().splitlines()
    return path, [json.loads(line) for line in lines]


def _iou(a: list[int], b: list[int] | tuple[int, ...]) -> float:
    iw = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    ih = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    inter = max(iw, 0) * max(ih, 0)
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def errors_of(runner: PipelineRunner, path: Path, truth: list[dict[str, Any]]
              ) -> list[tuple[float, float | None]]:
    """(true ttc, relative error or None for a null) of every scored object-frame."""
    runner.start_source()
    capture = cv2.VideoCapture(str(path))
    scored: list[tuple[float, float | None]] = []
    for row in truth:
        ok, image = capture.read()
        if not ok:
            raise SystemExit(f"{path}: ends before frame {row['frame']}")
        detections = runner.process(Frame(path.name, row["frame"], row["t"], image))
        tracked = [d for d in detections if d.extra.get("track_id") is not None]
        for obj in row["objects"]:
            if obj["visible"] < 0.99 or obj["ttc_s"] is None or obj["ttc_s"] > 5.0:
                continue
            overlaps = [(_iou(obj["bbox"], d.bbox), d) for d in tracked]
            best = max(overlaps, key=lambda o: o[0], default=None)
            if best is None or best[0] < 0.5:
                continue
            estimate = best[1].extra.get("ttc_s")
            error = None if estimate is None else abs(estimate / obj["ttc_s"] - 1)
            scored.append((obj["ttc_s"], error))
    return scored


def summary(scored: list[tuple[float, float | None]]) -> str:
    errors = np.array([e for _, e in scored if e is not None])
    nulls = sum(e is None for _, e in scored)
    if not len(errors):
        return f"no estimate ({nulls} null)"
    near = [e for t, e in scored if e is not None and t <= 2.0]
    far = [e for t, e in scored if e is not None and t > 2.0]
    over = int((errors > GOAL).sum())
    return (f"{len(errors):4d} estimates, {nulls:3d} null ({nulls / len(scored):.0%}); "
            f"median {np.median(errors):.1%}, p90 {np.percentile(errors, 90):.1%}, "
            f"p95 {np.percentile(errors, 95):.1%}, max {errors.max():.1%}; over 15 %: {over} "
            f"(within 2 s: {sum(e > GOAL for e in near)} of {len(near)}, "
            f"2 to 5 s: {sum(e > GOAL for e in far)} of {len(far)})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", nargs="+", choices=list(SETS), default=list(SETS))
    parser.add_argument("--seeds", nargs="+", type=int, help="score these seeds instead")
    parser.add_argument("--pipeline", default="red-obstacle-track")
    args = parser.parse_args()
    spec = load_pipeline_file(resolve_pipeline(args.pipeline))
    sets = {"seeds": tuple(args.seeds)} if args.seeds else {k: SETS[k] for k in args.set}
    print(f"pipeline {args.pipeline}; objects fully in view, true time to contact <= 5 s")
    for name, seeds in sets.items():
        every: list[tuple[float, float | None]] = []
        for seed in seeds:
            path, truth = clip_of(seed)
            scored = errors_of(PipelineRunner(spec), path, truth)
            every += scored
            print(f"  seed {seed:4d}: {summary(scored)}")
        print(f"  {name}: {summary(every)}")


if __name__ == "__main__":
    main()
