"""One aerovis process against the limits of the same work in a bare OpenCV loop.

Issue 11's benchmark items (a) and (e), on one 1280x720 H.264 clip (rendered once by
`samples/render.py`, cached in `benchmarks/out/`), alternating rounds in one run:

- (a) `red-obstacle-paper` through aerovis's runner (JSON lines to /dev/null) over decoding
  alone (`cv2.VideoCapture.read()` in a loop, FFmpeg's default threads); goal >= 0.8;
- (e) `entry-points-paper` through the runner over a bare OpenCV loop of seed 001's
  algorithm (blur, gray, Canny, dilate, external contours above 7000 px, approxPolyDP and the
  polygon's box, window or hole by vertex count); goal >= 1.1;

then the peak resident memory (VmHWM) of the `aerovis detect` command for each pipeline on
the clip and on the clip given four times (flat: frames stream through).

    python benchmarks/one_process.py [--frames 600] [--rounds 3] [--only a,e,memory] [--threads]

Each aerovis pipeline runs three ways: as shipped (the stage workers decode their frames
too), with a reader thread decoding ahead of the workers (how aerovis ran before), and with
every stage on the loop's thread. Besides frames/s each run prints its CPU time a frame (all
threads): on a machine shared with other work the frames/s of threaded runs depend on how
much of the second core is free, the CPU a frame much less. `--threads` adds one more pass of
every run with the CPU a frame of each thread (`thread_cpu.py`). `benchmarks/batch.py` (items
b to d) can import `item_a`, `item_e` and `peak_memory` from here.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from aerovis.allocator import keep_freed_buffers
from aerovis.frame import Frame
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.run import run_detect
from aerovis.sinks.jsonl import JsonlSink
from aerovis.sources.base import FrameSelection
from aerovis.sources.prefetch import Prefetcher
from aerovis.sources.video import VideoSource

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detect_throughput import _PEAK_WRAPPER, decode_only, render_clip
from thread_cpu import ThreadCpu, available

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"
GOAL_A = 0.8
GOAL_E = 1.1


def seed001_loop(path: Path) -> int:
    """Seed 001's getContours per frame, inline, as its script does it (no drawing)."""
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    kernel = np.ones((5, 5), np.uint8)
    count = 0
    while True:
        ok, image = capture.read()
        if not ok:
            return count
        gray = cv2.cvtColor(cv2.GaussianBlur(image, (9, 9), 1), cv2.COLOR_BGR2GRAY)
        dilated = cv2.dilate(cv2.Canny(gray, 172, 30), kernel, iterations=1)
        contours = cv2.findContours(dilated, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[-2]
        entries = []
        for contour in contours:
            area = cv2.contourArea(contour)
            if area > 7000:
                approx = cv2.approxPolyDP(contour, 0.01 * cv2.arcLength(contour, True), True)
                x, y, w, h = cv2.boundingRect(approx)
                label = "window" if len(approx) in (4, 5) else "hole"
                entries.append((label, x + w / 2, y + h / 2, area))
        count += 1


class ReadAhead:
    """A video source decoded on a reader thread a few frames ahead of whoever iterates it:
    given to `run_detect`, the stage workers take decoded frames from that thread, as they
    did before they decoded their frames themselves."""

    def __init__(self, source: VideoSource) -> None:
        self.source = source
        self.name = source.name

    def expected_frames(self) -> int | None:
        return self.source.expected_frames()

    def __iter__(self) -> Iterator[Frame]:
        reader = Prefetcher(self.source, depth=4)
        try:
            yield from reader
        finally:
            reader.close()


def pipeline_runner(pipeline: str, stage_threads: int | None = None,
                    read_ahead: bool = False) -> Callable[[Path], int]:
    """A run of a shipped pipeline through `run_detect`, JSON lines to /dev/null;
    `stage_threads` 0 runs every stage on the loop's thread (as before the stage workers);
    `read_ahead` puts a reader thread between the decoder and the workers."""

    def run(path: Path) -> int:
        runner = PipelineRunner(load_pipeline_file(resolve_pipeline(pipeline)))
        source = VideoSource(path, FrameSelection())
        with open(os.devnull, "w") as devnull:
            stats = run_detect(runner, [ReadAhead(source) if read_ahead else source],
                               [JsonlSink(devnull)], stage_threads=stage_threads)
        return stats.frames

    run.__name__ = pipeline
    return run


@dataclass
class Rates:
    """Frames/s and CPU milliseconds a frame of the rounds of one run."""

    fps: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)

    def add(self, work: Callable[[Path], int], path: Path) -> None:
        wall, cpu = time.perf_counter(), time.process_time()
        frames = work(path)
        self.fps.append(frames / (time.perf_counter() - wall))
        self.cpu_ms.append((time.process_time() - cpu) / frames * 1000)

    def line(self, name: str) -> str:
        rounds = ", ".join(f"{f:.0f}" for f in self.fps)
        return (f"  {name:<34} {statistics.median(self.fps):7.1f} frames/s  "
                f"{statistics.median(self.cpu_ms):5.2f} ms CPU a frame  (rounds: {rounds})")


def compare(path: Path, rounds: int, runs: dict[str, Callable[[Path], int]]) -> dict[str, Rates]:
    """Alternate the runs `rounds` times on the same clip."""
    rates = {name: Rates() for name in runs}
    for _ in range(rounds):
        for name, work in runs.items():
            rates[name].add(work, path)
    return rates


def ratio_of_medians(rates: dict[str, Rates], top: str, bottom: str) -> float:
    """The ratio of the two runs' median frames/s."""
    return statistics.median(rates[top].fps) / statistics.median(rates[bottom].fps)


def ratio_per_round(rates: dict[str, Rates], top: str, bottom: str) -> float:
    """The median over rounds of the ratio within each round (robust to a load change)."""
    return statistics.median(t / b for t, b in zip(rates[top].fps, rates[bottom].fps,
                                                   strict=True))


def report_threads(path: Path, runs: dict[str, Callable[[Path], int]]) -> None:
    """One more pass of every run, with the CPU a frame of each thread group."""
    if not available():
        print("  (per-thread CPU needs Linux's /proc; skipped)")
        return
    print("  CPU a frame per thread, one more pass of each run "
          f"(load average {os.getloadavg()[0]:.1f}):")
    for name, work in runs.items():
        frames, groups = ThreadCpu().measure(lambda work=work: work(path))
        parts = ", ".join(f"{group} {seconds / frames * 1000:.2f} ms"
                          for group, seconds in sorted(groups.items(), key=lambda g: -g[1]))
        total = sum(groups.values()) / frames * 1000
        print(f"    {name.strip():<34} {total:5.2f} ms: {parts}")


def report_ratios(rates: dict[str, Rates], goal: float) -> float:
    """Print each aerovis run's ratio to the reference (the first run); return the first's."""
    reference, *runs = list(rates)
    for name in runs:
        print(f"  {name.strip()} / {reference}: {ratio_of_medians(rates, name, reference):.2f}"
              f" (median of per-round ratios {ratio_per_round(rates, name, reference):.2f})")
    print(f"  goal >= {goal}")
    return ratio_of_medians(rates, runs[0], reference)


def aerovis_runs(pipeline: str) -> dict[str, Callable[[Path], int]]:
    """The three ways one pipeline is run: as shipped, with a reader thread ahead of the
    workers (before), every stage on the loop's thread (before the workers)."""
    return {f"aerovis {pipeline}": pipeline_runner(pipeline),
            "  same, reader thread ahead": pipeline_runner(pipeline, read_ahead=True),
            "  same, stages on one thread": pipeline_runner(pipeline, 0)}


def item_a(path: Path, rounds: int, threads: bool = False) -> float:
    """(a) red-obstacle-paper over decode only; prints the runs, returns the ratio."""
    runs = {"decode only (FFmpeg threads)": decode_only, **aerovis_runs("red-obstacle-paper")}
    rates = compare(path, rounds, runs)
    print("(a) one process over decoding alone")
    for name, rate in rates.items():
        print(rate.line(name))
    ratio = report_ratios(rates, GOAL_A)
    if threads:
        report_threads(path, runs)
    return ratio


def item_e(path: Path, rounds: int, threads: bool = False) -> float:
    """(e) entry-points-paper over the bare seed-001 loop; prints the runs, returns the ratio."""
    runs = {"bare OpenCV loop (seed 001)": seed001_loop, **aerovis_runs("entry-points-paper")}
    rates = compare(path, rounds, runs)
    print("(e) entry-points-paper over a bare loop of seed 001's algorithm")
    for name, rate in rates.items():
        print(rate.line(name))
    ratio = report_ratios(rates, GOAL_E)
    if threads:
        report_threads(path, runs)
    return ratio


def command_peak(path: Path, pipeline: str, repeat: int) -> tuple[int, float]:
    """Run `aerovis detect` on the clip given `repeat` times: its lines and peak RSS, MiB."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.jsonl"
        command = [sys.executable, "-c", _PEAK_WRAPPER, "detect", *[str(path)] * repeat,
                   "--pipeline", pipeline, "-q", "--out", str(out)]
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise SystemExit(f"aerovis detect failed ({result.returncode}): {result.stderr}")
        peak_kib = int(result.stderr.split("VmHWM:")[1].split()[0])
        return out.read_text().count("\n"), peak_kib / 1024


def peak_memory(path: Path) -> None:
    """Peak RSS of the command per pipeline, on the clip and on it four times."""
    print("peak resident memory of `aerovis detect` (one process)")
    for pipeline in ("red-obstacle-paper", "entry-points-paper"):
        short, peak_short = command_peak(path, pipeline, 1)
        long, peak_long = command_peak(path, pipeline, 4)
        print(f"  {pipeline:<22} {peak_short:.0f} MiB for {short} frames, "
              f"{peak_long:.0f} MiB for {long} frames")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--only", default="a,e,memory",
                        help="comma-separated items to run: a, e, memory")
    parser.add_argument("--threads", action="store_true",
                        help="one more pass of every run with the CPU a frame of each thread")
    args = parser.parse_args(argv)
    wanted = {item.strip() for item in args.only.split(",")}
    unknown = wanted - {"a", "e", "memory"}
    if unknown:
        parser.error(f"--only: unknown item(s) {', '.join(sorted(unknown))}; use a, e, memory")
    keep_freed_buffers()  # as the `aerovis` command does: every run here on the same allocator
    path = render_clip(args.frames)
    load = os.getloadavg()
    print(f"clip: {path.name}, {args.frames} frames 1280x720 H.264, {os.cpu_count()} cores, "
          f"OpenCV {cv2.__version__}, median of {args.rounds} rounds, "
          f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    if "a" in wanted:
        item_a(path, args.rounds, args.threads)
    if "e" in wanted:
        item_e(path, args.rounds, args.threads)
    if "memory" in wanted:
        peak_memory(path)
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
