"""Accuracy of the red-obstacle pipelines under field conditions, the entry-point pipelines on
the facades, and the speed of both red pipelines, in one run.

    python benchmarks/field_accuracy.py [--frames 54] [--rounds 3] [--seeds all]

Red obstacle: samples/render_field.py renders every condition (colour casts, haze, dark,
bright, exposure drift, motion blur, far, far at crf 30-36) from six groups of seeds: the
seeds the default's parameters were tuned on, and groups held out of that tuning, each
scored and reported separately (see SEED_GROUPS for which were looked at when). Clips are
cached in benchmarks/out/field/. Both pipelines run on the same decoded frames. Per
condition and seed group it prints:

- recall: frames with the obstacle where a detection's centre lies in the truth box (grown
  by 2 px);
- false obstacles: share of frames without the obstacle that get a detection;
- misplaced: frames with the obstacle whose detection lies elsewhere (clutter taken for it);
- centre error: median distance from the truth centre over the hits, px.

Entry points: samples/render_facades.py's `render_facades(folder)` renders the facades into a
temporary folder and benchmarks/entry_points.py's `evaluate(pipeline, rows)` scores each
entry-point pipeline on them (recall, window/hole accuracy, area error, false detections).

Speed: frames/s of a bare OpenCV loop running seed 000's algorithm, `red-obstacle-paper`,
`red-obstacle` and any `--also` pipeline file (red-obstacle-before-haze.yaml: the default
before its haze settings; `--also` files are scored for accuracy too) through aerovis's
runner (decoding on its reader thread, JSON lines to /dev/null) on the same 1280x720 clip,
alternating rounds, medians; and the ratio of each to the paper pipeline (goal for the
default: >= 0.6).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import cv2
from seed000_loop import largest_red

from aerovis.frame import Frame
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.run import run_detect
from aerovis.sinks.jsonl import JsonlSink
from aerovis.sources.base import FrameSelection
from aerovis.sources.video import VideoSource

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"
#: Seeds the default's thresholds were chosen on, and seeds kept out of that choice. The
#: held-out seeds scored the first robust default and the fresh ones the second; both were
#: then looked at (the strong saturation bound went from 170 to 160 after the held-out blue
#: cast), so the final seeds, rendered after that change, were the untouched check. The haze
#: round (haze varied across the frame, the haze rules) was tuned on 11-19 (haze only), and
#: the untouched seeds 401-403 were rendered and scored once at its end. The texture round
#: (`uniform_regions`) was tuned on 11-19 and 500-511 (haze only), and the check seeds
#: 601-603 were rendered and scored once at its end.
TUNING_SEEDS = (11, 12, 13)
HELD_OUT_SEEDS = (101, 102, 103)
FRESH_SEEDS = (201, 202, 203)
FINAL_SEEDS = (301, 302, 303)
UNTOUCHED_SEEDS = (401, 402, 403)
CHECK_SEEDS = (601, 602, 603)
#: More seeds the haze settings were tuned on (with 11-13; `--seeds haze-tuning`, not in `all`).
HAZE_TUNING_SEEDS = (14, 15, 16, 17, 18, 19, *range(500, 512))
SEED_GROUPS = {"tuning": TUNING_SEEDS, "held-out": HELD_OUT_SEEDS, "fresh": FRESH_SEEDS,
               "final": FINAL_SEEDS, "untouched": UNTOUCHED_SEEDS, "check": CHECK_SEEDS,
               "haze-tuning": HAZE_TUNING_SEEDS}
ALL_GROUPS = ("tuning", "held-out", "fresh", "final", "untouched", "check")
RED_PIPELINES = ("red-obstacle-paper", "red-obstacle")
ENTRY_PIPELINES = ("entry-points-paper", "entry-points")
HIT_MARGIN_PX = 2.0


def load_script(name: str, folder: Path) -> ModuleType:
    """Import a script from samples/ or benchmarks/ (folders of scripts, not packages)."""
    if name in sys.modules:
        return sys.modules[name]
    sys.path.insert(0, str(folder))
    spec = importlib.util.spec_from_file_location(name, folder / f"{name}.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    return module


@dataclass
class Score:
    """Counts over the frames of one condition, seed group and pipeline."""

    present: int = 0
    hits: int = 0
    misplaced: int = 0
    absent: int = 0
    false_frames: int = 0
    errors: list[float] = field(default_factory=list)

    def add(self, truth: dict[str, Any], detections: Sequence[Any]) -> None:
        """Score one frame's detections against its truth row."""
        if not truth["present"]:
            self.absent += 1
            self.false_frames += bool(detections)
            return
        self.present += 1
        x, y, w, h = truth["bbox"]
        m = HIT_MARGIN_PX
        inside = [d for d in detections if x - m <= d.center[0] <= x + w - 1 + m
                  and y - m <= d.center[1] <= y + h - 1 + m]
        if inside:
            self.hits += 1
            self.errors.append(min(math.dist(d.center, truth["center"]) for d in inside))
        elif detections:
            self.misplaced += 1

    def row(self) -> dict[str, Any]:
        return {
            "recall": round(self.hits / self.present, 3) if self.present else None,
            "false_pct": round(100 * self.false_frames / self.absent, 2) if self.absent else None,
            "misplaced": self.misplaced,
            "centre_median_px": round(statistics.median(self.errors), 2) if self.errors else None,
            "frames": f"{self.present}+{self.absent}",
        }


def field_clip(render_field: ModuleType, condition: Any, seed: int,
               frames: int) -> tuple[Path, list[dict[str, Any]]]:
    """The clip of one condition and seed, rendered once and cached with its truth."""
    folder = OUT / "field" / f"seed{seed}-{frames}"
    path, truth_path = folder / f"{condition.name}.mp4", folder / f"{condition.name}.truth.jsonl"
    if not (path.exists() and truth_path.exists()):
        rows = render_field.render_condition(path, condition, seed, frames, preset="veryfast")
        truth_path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path, [json.loads(line) for line in truth_path.read_text().splitlines()]


def score_clip(path: Path, truth: list[dict[str, Any]], runners: dict[str, PipelineRunner],
               scores: dict[str, Score]) -> None:
    """Run every pipeline on the clip's decoded frames and score them."""
    for runner in runners.values():
        runner.start_source()
    capture = cv2.VideoCapture(str(path))
    for row in truth:
        ok, image = capture.read()
        if not ok:
            raise SystemExit(f"{path}: ends before frame {row['frame']}")
        frame = Frame(path.name, row["frame"], row["t"], image)
        for name, runner in runners.items():
            scores[name].add(row, runner.process(frame))


def red_pipelines(also: Sequence[Path] = ()) -> dict[str, str]:
    """Column name -> pipeline (a shipped name or a file) of both red pipelines and `also`."""
    return {**{p: p for p in RED_PIPELINES}, **{f.name: str(f) for f in also}}


def red_accuracy(frames: int, conditions: Sequence[Any], groups: Sequence[str],
                 also: Sequence[Path] = ()) -> list[dict[str, Any]]:
    """One result row per condition, seed group and pipeline."""
    render_field = load_script("render_field", REPO / "samples")
    results = []
    for condition in conditions:
        for group in groups:
            seeds = SEED_GROUPS[group]
            runners = {name: PipelineRunner(load_pipeline_file(resolve_pipeline(pipeline)))
                       for name, pipeline in red_pipelines(also).items()}
            scores = {name: Score() for name in runners}
            for seed in seeds:
                path, truth = field_clip(render_field, condition, seed, frames)
                score_clip(path, truth, runners, scores)
            for pipeline, score in scores.items():
                results.append({"condition": condition.name, "seeds": group,
                                "pipeline": pipeline, **score.row()})
            print(f"  {condition.name} ({group}): "
                  + "; ".join(f"{p} {json.dumps(s.row())}" for p, s in scores.items()),
                  flush=True)
    return results


def entry_accuracy() -> list[dict[str, Any]]:
    """Score the entry-point pipelines on freshly rendered facades."""
    render_facades = load_script("render_facades", REPO / "samples")
    entry_points = load_script("entry_points", REPO / "benchmarks")
    with tempfile.TemporaryDirectory() as tmp:
        rows = render_facades.render_facades(Path(tmp) / "facades")
        # evaluate() reads each row's file (and the calibration picture) under SAMPLES.
        entry_points.SAMPLES = Path(tmp)
        return [entry_points.evaluate(pipeline, rows) for pipeline in ENTRY_PIPELINES]


def speed_clip(frames: int) -> Path:
    """A 1280x720 clip of the sample renderer, cached under benchmarks/out."""
    path = OUT / f"red-obstacle-{frames}.mp4"
    if not path.exists():
        load_script("render", REPO / "samples").render_clip(path, frames=frames)
    return path


def bare_loop(path: Path) -> int:
    """Seed 000's algorithm inline in an OpenCV loop: the reference for both pipelines."""
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    count = 0
    while True:
        ok, image = capture.read()
        if not ok:
            return count
        largest_red(image)
        count += 1


def pipeline_run(pipeline: str, path: Path) -> int:
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline(pipeline)))
    with open(os.devnull, "w") as devnull:
        stats = run_detect(runner, [VideoSource(path, FrameSelection())], [JsonlSink(devnull)])
    return stats.frames


def speed(frames: int, rounds: int, also: Sequence[Path] = ()) -> dict[str, float]:
    """Median frames/s of the bare loop, both red pipelines and any `also` pipeline files,
    alternating rounds."""
    path = speed_clip(frames)
    bare = "bare OpenCV loop (seed 000)"
    pipelines = red_pipelines(also)
    runs: dict[str, list[float]] = {bare: [], **{name: [] for name in pipelines}}
    for _ in range(rounds):
        for name in runs:
            started = time.perf_counter()
            done = bare_loop(path) if name == bare else pipeline_run(pipelines[name], path)
            runs[name].append(done / (time.perf_counter() - started))
    return {name: round(statistics.median(rates), 1) for name, rates in runs.items()}


def markdown_table(results: list[dict[str, Any]], groups: Sequence[str],
                   also: Sequence[Path] = ()) -> str:
    """Recall / false obstacles / centre error, a column per pipeline and seed group."""
    conditions = list(dict.fromkeys(r["condition"] for r in results))
    columns = [(p, g) for p in red_pipelines(also) for g in groups]
    lines = ["| condition | " + " | ".join(f"{p} ({g})" for p, g in columns) + " |",
             "|---" * (len(columns) + 1) + "|"]
    for condition in conditions:
        cells = []
        for pipeline, group in columns:
            (r,) = [r for r in results if (r["condition"], r["pipeline"], r["seeds"])
                    == (condition, pipeline, group)]
            error = "-" if r["centre_median_px"] is None else f"{r['centre_median_px']:.1f}"
            cells.append(f"{r['recall']:.2f} / {r['false_pct']:.1f} % / {error}")
        lines.append(f"| {condition} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=54, help="frames per field clip")
    parser.add_argument("--speed-frames", type=int, default=600)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--conditions", nargs="*", help="only these conditions")
    parser.add_argument("--seeds", choices=[*SEED_GROUPS, "all"], default="all",
                        help="which seed group to score (all: every group)")
    parser.add_argument("--skip", nargs="*", default=[], choices=["red", "entry", "speed"])
    parser.add_argument("--also", nargs="*", type=Path, default=[],
                        help="pipeline files to score and time too (e.g. an earlier default, "
                        "benchmarks/red-obstacle-before-haze.yaml)")
    args = parser.parse_args(argv)
    render_field = load_script("render_field", REPO / "samples")
    conditions = [c for c in render_field.CONDITIONS
                  if not args.conditions or c.name in args.conditions]
    print(f"{os.cpu_count()} cores, OpenCV {cv2.__version__}; "
          + ", ".join(f"{name} seeds {seeds}" for name, seeds in SEED_GROUPS.items())
          + f", {args.frames} frames a clip")
    if "red" not in args.skip:
        groups = ALL_GROUPS if args.seeds == "all" else (args.seeds,)
        results = red_accuracy(args.frames, conditions, groups, args.also)
        print("\nrecall / false obstacles (share of frames without one) / centre error median px")
        print(markdown_table(results, groups, args.also))
    if "entry" not in args.skip:
        print("\nentry points on the rendered facades")
        for result in entry_accuracy():
            print("  " + json.dumps(result))
    if "speed" not in args.skip:
        rates = speed(args.speed_frames, args.rounds, args.also)
        print(f"\nframes/s on a 1280x720 clip ({args.speed_frames} frames, median of "
              f"{args.rounds} rounds)")
        for name, rate in rates.items():
            print(f"  {name:<30} {rate:8.1f}")
        ratio = rates["red-obstacle"] / rates["red-obstacle-paper"]
        print(f"  red-obstacle / red-obstacle-paper: {ratio:.2f} (goal >= 0.6)")
        for extra in args.also:
            print(f"  {extra.name} / red-obstacle-paper: "
                  f"{rates[extra.name] / rates['red-obstacle-paper']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
