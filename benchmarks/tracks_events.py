"""The cost of `track`, `time_to_contact`, `steering` and `events` on a busy clip.

Renders (once, cached in benchmarks/out/) a 1280x720 H.264 clip with ten red obstacles in
view at once (samples/render_tracks.py), then times, alternating rounds on the same frames:

- **bare OpenCV loop**: decode, HSV mask, erode/dilate, every contour with its enclosing
  circle and moments, inline;
- **detection only**: the `red-obstacle-track` pipeline without its last four stages;
- **with tracks and events**: the whole `red-obstacle-track` pipeline;

`--detection paper` swaps red-obstacle-track's detection stages (the default's robust ones)
for seed 000's (`red-obstacle-paper`, every region kept), about twice as fast, so that the
same decision stages are a larger share of the frame time (the earlier measurements' setup).

both aerovis runs through `run_detect` with JSON lines to /dev/null, after one warm-up run of
each (the first use of `track` imports scipy.optimize, about 0.3 s once per process). Prints
frames/s and CPU time a frame of the whole process, the ratio of the full pipeline to
detection only (goal: >= 0.9), the extra CPU a frame the decision stages cost, and both
runs against the bare loop.

`--pipeline red-obstacle --clip samples/red-obstacle.mp4` measures the same for the default
pipeline (one obstacle a frame) on the sample clip.

    python benchmarks/tracks_events.py [--frames 300] [--rounds 3] [--detection default|paper]
        [--pipeline NAME] [--clip PATH]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import yaml
from seed000_loop import red_mask

from aerovis.pipeline.loader import PipelineSpec, load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.run import run_detect
from aerovis.sinks.jsonl import JsonlSink
from aerovis.sources.base import FrameSelection
from aerovis.sources.video import VideoSource

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"
DECISION_STAGES = ("track", "time_to_contact", "steering", "events")


def render_clip(frames: int) -> Path:
    path = OUT / f"tracks-swarm-{frames}.mp4"
    if path.exists():
        return path
    spec = importlib.util.spec_from_file_location("render_tracks",
                                                  REPO / "samples" / "render_tracks.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["render_tracks"] = module
    spec.loader.exec_module(module)
    OUT.mkdir(parents=True, exist_ok=True)
    module.render_clip(path, module.plan_swarm(5, frames))
    return path


def bare_loop(path: Path) -> int:
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    count = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        mask = red_mask(image)
        for contour in cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[-2]:
            cv2.contourArea(contour)
            cv2.boundingRect(contour)
            cv2.moments(contour)
            cv2.minEnclosingCircle(contour)
        count += 1
    return count


def paper_track_pipeline() -> Path:
    """red-obstacle-track with seed 000's detection stages (every region kept)."""
    paper = yaml.safe_load(resolve_pipeline("red-obstacle-paper").read_text())["stages"]
    track = yaml.safe_load(resolve_pipeline("red-obstacle-track").read_text())
    for stage in paper:
        if isinstance(stage, dict) and "contours" in stage:
            stage["contours"]["keep"] = "all"
    decisions = [s for s in track["stages"] if next(iter(s)) in DECISION_STAGES]
    track.update(name="red-obstacle-track-paper", stages=paper + decisions)
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "red-obstacle-track-paper.yaml"
    path.write_text(yaml.safe_dump(track, sort_keys=False))
    return path


def pipelines(detection_stages: str = "default", name: str = "red-obstacle-track"
              ) -> tuple[PipelineSpec, PipelineSpec]:
    path = (paper_track_pipeline() if detection_stages == "paper" else resolve_pipeline(name))
    full = load_pipeline_file(path, hfov_deg=80.0)
    detection = PipelineSpec(full.name, full.description, full.path,
                             [s for s in full.stages if s.name not in DECISION_STAGES])
    return detection, full


def in_process(spec: PipelineSpec) -> Callable[[Path], int]:
    def run(path: Path) -> int:
        with open(os.devnull, "w") as devnull:
            stats = run_detect(PipelineRunner(spec), [VideoSource(path, FrameSelection())],
                               [JsonlSink(devnull)])
        return stats.frames
    return run


def timed(work: Callable[[Path], int], path: Path) -> tuple[float, float]:
    """Frames per second, and CPU seconds a frame of the whole process (every thread:
    decoding, stage workers, the loop), which the machine's other load changes far less."""
    started, cpu = time.perf_counter(), time.process_time()
    frames = work(path)
    return (frames / (time.perf_counter() - started),
            (time.process_time() - cpu) / max(frames, 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--detection", choices=("default", "paper"), default="default")
    parser.add_argument("--pipeline", default="red-obstacle-track")
    parser.add_argument("--clip", type=Path, help="another clip (default: the rendered swarm)")
    args = parser.parse_args()
    path = args.clip or render_clip(args.frames)
    detection, full = pipelines(args.detection, args.pipeline)
    runs = {"bare OpenCV loop": bare_loop, "detection only": in_process(detection),
            "with tracks and events": in_process(full)}
    rates: dict[str, list[float]] = {name: [] for name in runs}
    cpus: dict[str, list[float]] = {name: [] for name in runs}
    # Warm-up: `track` imports scipy.optimize (about 0.3 s, once per process) on first use;
    # that is start-up, not throughput.
    for job in runs.values():
        job(path)
    for _ in range(args.rounds):
        for name, job in runs.items():
            rate, cpu = timed(job, path)
            rates[name].append(rate)
            cpus[name].append(cpu)
    medians = {name: statistics.median(r) for name, r in rates.items()}
    cpu_ms = {name: 1e3 * statistics.median(c) for name, c in cpus.items()}
    what = "" if args.clip else f", {args.frames} frames 1280x720 H.264, 10 obstacles"
    print(f"clip: {path.name}{what}, pipeline {full.name}, {os.cpu_count()} cores, OpenCV "
          f"{cv2.__version__}, median of {args.rounds} rounds, {args.detection} detection "
          f"stages, load average {os.getloadavg()[0]:.1f}")
    for name, rate in medians.items():
        print(f"  {name:<24} {rate:8.1f} frames/s, {cpu_ms[name]:6.2f} ms of CPU a frame")
    bare = medians["bare OpenCV loop"]
    print(f"  ratio with/without tracks and events: "
          f"{medians['with tracks and events'] / medians['detection only']:.2f} (goal >= 0.9)")
    print(f"  CPU a frame of track, time_to_contact, steering, events and their output: "
          f"{cpu_ms['with tracks and events'] - cpu_ms['detection only']:.2f} ms "
          f"({cpu_ms['with tracks and events'] / cpu_ms['detection only']:.3f}x the CPU of "
          f"detection only)")
    print(f"  ratio to the bare loop: detection only {medians['detection only'] / bare:.2f}, "
          f"with tracks and events {medians['with tracks and events'] / bare:.2f}")


if __name__ == "__main__":
    main()
