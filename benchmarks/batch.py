"""Batch runs at scale: many files on N workers, one long video in pieces, Ray against local.

Every measurement runs the batch driver in this process (the code `aerovis detect --out-dir`
runs, minus argument parsing), with the `red-obstacle` pipeline's detection stages (its
tracks and events left out, see `detection_pipeline`) on clips rendered once by
`samples/render_batch.py` (1280x720 H.264, cached in benchmarks/out/batch/). Rounds alternate
the runs being compared, so both see the same load; the median is reported. Beside each
aerovis ratio is the same ratio for a bare OpenCV loop (decode + seed 000's algorithm) run in
one and in two processes on the same files: what this machine can give two workers at most.

    python benchmarks/batch.py [--only b,c,d] [--rounds 3] [--clips 20] [--clip-frames 90]
                               [--long-frames 1800] [--chunk-frames 300]

(b) 20 short clips, --jobs 2 against --jobs 1 (goal >= 1.7x);
(c) one long video, --chunk-frames K with --jobs 2, against one process (goal >= 1.6x);
(d) Ray with 2 CPUs against --jobs 2 on (b)'s clips (goal >= 0.85x), with and without the
    private Ray instance's start-up;
and the peak resident memory of each worker (from the manifest) and of the driver.
(a) and (e), one process's speed, belong to benchmarks/detect_throughput.py and
benchmarks/entry_points.py (the `perf` work); `bench_a` here is a short version of (a).
"""

from __future__ import annotations

import argparse
import importlib.util
import multiprocessing
import os
import resource
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import yaml

from aerovis.allocator import keep_freed_buffers
from aerovis.batch.driver import BatchDriver, BatchRequest
from aerovis.batch.engine import Engine
from aerovis.batch.local import LocalEngine
from aerovis.batch.settings import RunSettings
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.run import run_detect
from aerovis.sinks.jsonl import JsonlSink
from aerovis.sources.base import FrameSelection
from aerovis.sources.video import VideoSource

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out" / "batch"


def detection_pipeline() -> str:
    """The default's detection stages (up to its `emit`) without its tracks and events, as a
    file: `--chunk-frames` refuses a pipeline with state across frames, and (b), (c) and (d)
    should run the same work."""
    data = yaml.safe_load(resolve_pipeline("red-obstacle").read_text(encoding="utf-8"))
    stages = data["stages"]
    last = next(i for i, stage in enumerate(stages) if isinstance(stage, dict) and "emit" in stage)
    data.update(name="red-obstacle-detection", stages=stages[: last + 1])
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "red-obstacle-detection.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return str(path)


PIPELINE = detection_pipeline()


def _renderer():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("render_batch",
                                                  REPO / "samples" / "render_batch.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["render_batch"] = module
    spec.loader.exec_module(module)
    return module


def short_clips(count: int, frames: int) -> list[Path]:
    """`count` clips of `frames` frames, seeds 900.. (cached)."""
    render = _renderer()
    paths = []
    for i in range(count):
        path = OUT / f"short-{frames}f-{i:03d}.mp4"
        if not path.exists():
            render.render_clip(path, frames, seed=900 + i, keyint=30, bframes=2)
        paths.append(path)
    return paths


def long_clip(frames: int) -> Path:
    path = OUT / f"long-{frames}f.mp4"
    if not path.exists():
        _renderer().render_clip(path, frames, seed=977, keyint=60, bframes=2)
    return path


# --- bare OpenCV reference ----------------------------------------------------------------------

def bare_loop(path: str) -> int:
    """Decode and seed 000's algorithm, inline, as a hand-written script would."""
    lower, upper = np.array([0, 100, 20], np.uint8), np.array([5, 255, 255], np.uint8)
    lower1, upper1 = np.array([175, 100, 20], np.uint8), np.array([179, 255, 255], np.uint8)
    capture = cv2.VideoCapture(path, cv2.CAP_FFMPEG)
    count = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        mask = cv2.add(cv2.inRange(hsv, lower, upper), cv2.inRange(hsv, lower1, upper1))
        mask = cv2.dilate(cv2.erode(mask, None, iterations=2), None, iterations=2)
        contours = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[-2]
        if contours:
            largest = max(contours, key=cv2.contourArea)
            cv2.minEnclosingCircle(largest)
            cv2.moments(largest)
        count += 1
    return count


def cpu_seconds() -> float:
    """CPU time of this process and of its ended children (workers, once joined)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def bare_processes(paths: list[Path], processes: int) -> float:
    """Seconds for the bare loop over every file, in one or more spawned processes."""
    started = time.perf_counter()
    if processes == 1:
        for path in paths:
            bare_loop(str(path))
    else:
        with multiprocessing.get_context("spawn").Pool(processes) as pool:
            pool.map(bare_loop, [str(p) for p in paths], chunksize=1)
    return time.perf_counter() - started


# --- aerovis runs -----------------------------------------------------------------------------

class _Quiet:
    def begin(self, inputs: int, skipped: int) -> None:
        pass

    def frames(self, count: int) -> None:
        pass

    def input_finished(self, status: str) -> None:
        pass


class _KeptEngine:
    """An engine started before the timing, closed after it (for Ray's start-up)."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        return getattr(self.engine, name)

    def close(self) -> None:
        pass


def batch_run(paths: list[Path], jobs: int, chunk_frames: int | None = None,
              make_engine: Callable[[BatchRequest], Engine] | None = None
              ) -> tuple[float, list[float]]:
    """Seconds of one batch run into a fresh folder, and each input's worker peak RSS; the
    CPU seconds it took (this process and its workers) go to `CPU_SPENT`."""
    settings = RunSettings.of(PIPELINE)
    with tempfile.TemporaryDirectory() as folder:
        request = BatchRequest(out_dir=Path(folder), inputs=[str(p) for p in paths],
                               settings=settings, jobs=jobs, chunk_frames=chunk_frames)
        engine_of = make_engine or (lambda r: LocalEngine(r.settings, r.jobs))
        driver = BatchDriver(request, lambda m: None, lambda m: None, _Quiet(), engine_of)
        started, cpu_before = time.perf_counter(), cpu_seconds()
        failed = driver.prepare()
        result = driver.run(failed, lambda: False)
        seconds = time.perf_counter() - started
        CPU_SPENT.append(cpu_seconds() - cpu_before)
    bad = [e for e in result.entries if e.status != "done"]
    if bad or failed:
        raise SystemExit(f"batch run failed: {bad or failed}")
    return seconds, [e.worker_peak_rss_mib or 0.0 for e in result.entries]


def one_process(path: Path) -> float:
    """Seconds of the plain sequential path (`aerovis detect FILE --out X`) in this process."""
    runner = PipelineRunner(load_pipeline_file(Path(PIPELINE)))
    with tempfile.TemporaryDirectory() as folder:
        sink = JsonlSink.to_file(Path(folder) / "out.jsonl")
        started = time.perf_counter()
        run_detect(runner, [VideoSource(path, FrameSelection())], [sink])
        seconds = time.perf_counter() - started
        sink.close()
    return seconds


#: CPU seconds of each batch_run, in order (local engine only: Ray's workers are not ours).
CPU_SPENT: list[float] = []


def _median(values: list[float]) -> float:
    return statistics.median(values)


def bench_a(frames: int, rounds: int) -> None:
    """(a) short: `red-obstacle-paper` in one process over decoding alone, same clip."""
    path = long_clip(frames)
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline("red-obstacle-paper")))
    decode, paper = [], []
    for _ in range(rounds):
        started = time.perf_counter()
        capture, count = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG), 0
        while capture.read()[0]:
            count += 1
        decode.append(count / (time.perf_counter() - started))
        with open(os.devnull, "w") as devnull:
            stats = run_detect(runner, [VideoSource(path, FrameSelection())],
                               [JsonlSink(devnull)])
        paper.append(stats.frames / stats.seconds)
    print(f"(a) {path.name}: decode only {_median(decode):.1f} frames/s, red-obstacle-paper "
          f"{_median(paper):.1f} frames/s, ratio {_median(paper) / _median(decode):.2f} "
          "(goal >= 0.8)")


def bench_b(clips: list[Path], rounds: int) -> list[float]:
    """(b) many short clips: --jobs 2 against --jobs 1, and the bare loop's 2 vs 1."""
    one, two, bare1, bare2, peaks, cpu1, cpu2 = [], [], [], [], [], [], []
    for _ in range(rounds):
        seconds, _ = batch_run(clips, 1)
        one.append(seconds)
        cpu1.append(CPU_SPENT[-1])
        seconds, peak = batch_run(clips, 2)
        two.append(seconds)
        cpu2.append(CPU_SPENT[-1])
        peaks += peak
        bare1.append(bare_processes(clips, 1))
        bare2.append(bare_processes(clips, 2))
    frames = sum(VideoSource(p, FrameSelection()).frame_count for p in clips)
    print(f"(b) {len(clips)} clips, {frames} frames: --jobs 1 {_median(one):.2f} s "
          f"({frames / _median(one):.1f} frames/s), --jobs 2 {_median(two):.2f} s "
          f"({frames / _median(two):.1f} frames/s): speed-up {_median(one) / _median(two):.2f}x "
          f"(goal >= 1.7x); bare loop 1 process {_median(bare1):.2f} s, 2 processes "
          f"{_median(bare2):.2f} s: {_median(bare1) / _median(bare2):.2f}x; aerovis --jobs 2 / "
          f"bare 2 processes: {_median(bare2) / _median(two):.2f}")
    print(f"    CPU a frame: --jobs 1 {_median(cpu1) / frames * 1000:.2f} ms, --jobs 2 "
          f"{_median(cpu2) / frames * 1000:.2f} ms (start-up of workers included)")
    return peaks


def bench_c(path: Path, chunk_frames: int, rounds: int) -> list[float]:
    """(c) one long video: --chunk-frames with --jobs 2 against the plain one-process run."""
    single, chunked, bare1, peaks, cpu_single, cpu_chunked = [], [], [], [], [], []
    for _ in range(rounds):
        cpu_before = cpu_seconds()
        single.append(one_process(path))
        cpu_single.append(cpu_seconds() - cpu_before)
        seconds, peak = batch_run([path], 2, chunk_frames=chunk_frames)
        chunked.append(seconds)
        cpu_chunked.append(CPU_SPENT[-1])
        peaks += peak
        bare1.append(bare_processes([path], 1))
    frames = VideoSource(path, FrameSelection()).frame_count
    print(f"(c) {path.name}, {frames} frames: one process {_median(single):.2f} s "
          f"({frames / _median(single):.1f} frames/s), --chunk-frames {chunk_frames} --jobs 2 "
          f"{_median(chunked):.2f} s ({frames / _median(chunked):.1f} frames/s): speed-up "
          f"{_median(single) / _median(chunked):.2f}x (goal >= 1.6x); bare loop 1 process "
          f"{_median(bare1):.2f} s")
    print(f"    CPU a frame: one process {_median(cpu_single) / frames * 1000:.2f} ms, "
          f"in pieces {_median(cpu_chunked) / frames * 1000:.2f} ms")
    return peaks


def bench_d(clips: list[Path], rounds: int) -> list[float]:
    """(d) Ray with 2 CPUs against --jobs 2 on the same clips."""
    from aerovis.batch.ray_engine import RayEngine

    settings = RunSettings.of(PIPELINE)
    started = time.perf_counter()
    ray_engine = RayEngine(settings, None, 2)
    start_up = time.perf_counter() - started
    local, ray_runs, peaks = [], [], []
    try:
        for _ in range(rounds):
            local.append(batch_run(clips, 2)[0])
            seconds, peak = batch_run(clips, 2, make_engine=lambda r: _KeptEngine(ray_engine))
            ray_runs.append(seconds)
            peaks += peak
    finally:
        ray_engine.close()
    ratio = _median(local) / _median(ray_runs)
    with_start = _median(local) / (_median(ray_runs) + start_up)
    print(f"(d) {len(clips)} clips: --jobs 2 {_median(local):.2f} s, Ray 2 CPUs "
          f"{_median(ray_runs):.2f} s: Ray/local speed {ratio:.2f}x (goal >= 0.85x); with the "
          f"private Ray's start-up ({start_up:.1f} s, once a run) {with_start:.2f}x")
    return peaks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="b,c,d", help="comma-separated: a, b, c, d")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--clips", type=int, default=20)
    parser.add_argument("--clip-frames", type=int, default=90)
    parser.add_argument("--long-frames", type=int, default=1800)
    parser.add_argument("--chunk-frames", type=int, default=300)
    args = parser.parse_args()
    keep_freed_buffers()
    wanted = set(args.only.split(","))
    load = os.getloadavg()
    print(f"{os.cpu_count()} cores, load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}, "
          f"OpenCV {cv2.__version__}, median of {args.rounds} rounds")
    peaks: list[float] = []
    if "a" in wanted:
        bench_a(args.long_frames, args.rounds)
    if "b" in wanted or "d" in wanted:
        clips = short_clips(args.clips, args.clip_frames)
    if "b" in wanted:
        peaks += bench_b(clips, args.rounds)
    if "c" in wanted:
        peaks += bench_c(long_clip(args.long_frames), args.chunk_frames, args.rounds)
    if "d" in wanted:
        peaks += bench_d(clips, args.rounds)
    driver = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    if peaks:
        print(f"peak RSS per worker: median {_median(peaks):.0f} MiB, max {max(peaks):.0f} MiB; "
              f"this driver process {driver:.0f} MiB")
    load = os.getloadavg()
    print(f"load average after: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")


if __name__ == "__main__":
    main()
