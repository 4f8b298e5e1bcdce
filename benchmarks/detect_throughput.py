"""Throughput of `aerovis detect` against a bare OpenCV loop doing the same work.

Both read the same 1280x720 H.264 clip in the same run: the bare loop decodes with
`cv2.VideoCapture` and runs seed 000's algorithm inline, one frame after the other; aerovis runs
the `red-obstacle` pipeline through its runner, JSON lines and all (to /dev/null). Rounds
alternate so that both see the same machine state; the median of each is reported.

    python benchmarks/detect_throughput.py [--frames 600] [--rounds 3]

Prints frames/s of decoding alone, the bare loop, aerovis (in-process) and the `aerovis detect`
command (a fresh process, start-up included), and the ratio aerovis / bare (goal: >= 1.0).
Peak resident memory of the command is printed too, to show it does not grow with the clip.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
from seed000_loop import largest_red

from aerovis.allocator import keep_freed_buffers
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.run import run_detect
from aerovis.sinks.jsonl import JsonlSink
from aerovis.sources.base import FrameSelection
from aerovis.sources.video import VideoSource

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"


def render_clip(frames: int) -> Path:
    """A clip of `frames` frames from the samples renderer, cached under benchmarks/out."""
    path = OUT / f"red-obstacle-{frames}.mp4"
    if path.exists():
        return path
    spec = importlib.util.spec_from_file_location("render", REPO / "samples" / "render.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["render"] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    OUT.mkdir(parents=True, exist_ok=True)
    module.render_clip(path, frames=frames)
    return path


def decode_only(path: Path) -> int:
    """Frames decoded to BGR by OpenCV with FFmpeg's default threads, nothing else."""
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    count = 0
    while capture.read()[0]:
        count += 1
    return count


def bare_loop(path: Path) -> int:
    """Seed 000's callback per frame, inline, as a hand-written OpenCV script would do it."""
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    count = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        largest_red(image)
        count += 1
    return count


def aerovis_in_process(path: Path) -> int:
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline("red-obstacle")))
    with open(os.devnull, "w") as devnull:
        stats = run_detect(runner, [VideoSource(path, FrameSelection())], [JsonlSink(devnull)])
    return stats.frames


# Runs the CLI and reports the process's own peak resident memory (VmHWM belongs to the new
# process image; ru_maxrss would also count the benchmark's memory inherited through fork).
_PEAK_WRAPPER = """
import atexit, sys
def report():
    with open("/proc/self/status") as status:
        sys.stderr.write(next(line for line in status if line.startswith("VmHWM:")))
atexit.register(report)
from aerovis.cli.app import main
main(sys.argv[1:])
"""


def command_run(path: Path, repeat: int = 1) -> tuple[int, float]:
    """Run `aerovis detect` on the clip (given `repeat` times); its frames and peak RSS, MiB."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.jsonl"
        command = [sys.executable, "-c", _PEAK_WRAPPER, "detect", *[str(path)] * repeat,
                   "-q", "--out", str(out)]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise SystemExit(f"aerovis detect failed ({result.returncode}): {result.stderr}")
        peak_kib = int(result.stderr.split("VmHWM:")[1].split()[0])
        return out.read_text().count("\n"), peak_kib / 1024


def aerovis_command(path: Path) -> int:
    return command_run(path)[0]


def timed(work: Callable[[Path], int], path: Path) -> float:
    """Frames per second of one run of `work`."""
    started = time.perf_counter()
    frames = work(path)
    return frames / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    keep_freed_buffers()  # as the `aerovis` command does: every run here on the same allocator
    path = render_clip(args.frames)
    runs: dict[str, list[float]] = {"decode only": [], "bare OpenCV loop": [],
                                   "aerovis (in-process)": [], "aerovis detect (command)": []}
    work = [decode_only, bare_loop, aerovis_in_process, aerovis_command]
    for _ in range(args.rounds):
        for name, job in zip(runs, work, strict=True):
            runs[name].append(timed(job, path))
    print(f"clip: {path.name}, {args.frames} frames 1280x720 H.264, {os.cpu_count()} cores, "
          f"OpenCV {cv2.__version__}, median of {args.rounds} rounds")
    medians = {name: statistics.median(rates) for name, rates in runs.items()}
    for name, rate in medians.items():
        print(f"  {name:<26} {rate:8.1f} frames/s")
    bare = medians["bare OpenCV loop"]
    print(f"  ratio aerovis/bare: in-process {medians['aerovis (in-process)'] / bare:.2f}, "
          f"command {medians['aerovis detect (command)'] / bare:.2f}  (goal >= 1.0)")
    frames_1, peak_1 = command_run(path, repeat=1)
    frames_4, peak_4 = command_run(path, repeat=4)
    print(f"  peak RSS of the command: {peak_1:.0f} MiB for {frames_1} frames, "
          f"{peak_4:.0f} MiB for {frames_4} frames (flat: frames stream through)")


if __name__ == "__main__":
    main()
