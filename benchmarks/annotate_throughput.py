"""What `--annotate` costs: detect with and without an annotated MP4 (and a live stream).

All runs read the same 1280x720 H.264 clip (rendered once by `samples/render.py`, cached in
`benchmarks/out/`) in the same process, in alternating rounds, median reported:

- **bare loop + annotate**: seed 000's algorithm, the box and circle drawn with OpenCV and
  the frame encoded with PyAV's libx264 (same options as aerovis), inline, one thread;
- **aerovis detect**: the `red-obstacle` pipeline through `run_detect`, JSON lines to
  /dev/null;
- **aerovis detect --annotate out.mp4**: the same plus the annotated MP4 sink;
- **aerovis detect --annotate udp://**: the same with the live MPEG-TS sink to a loopback
  port, frames the encoder could not keep up with dropped and counted;
- **--annotate-scale 0.5**, and the `person` pipeline with and without `--annotate` (on its
  first 150 frames, where the default model is installed).

    python benchmarks/annotate_throughput.py [--frames 600] [--rounds 3]

The goal: `--annotate` to a file keeps >= 0.7x the frames/s of the same run without it.
Peak resident memory of the command with `--annotate` is printed for the clip and for a
clip four times as long, to show that it stays flat.
"""

from __future__ import annotations

import argparse
import os
import resource
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import av
import cv2

from aerovis.allocator import keep_freed_buffers
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.run import run_detect
from aerovis.sinks.annotated_stream import AnnotatedStreamSink
from aerovis.sinks.annotated_video import AnnotatedVideoSink, video_rate
from aerovis.sinks.h264 import FILE_OPTIONS
from aerovis.sinks.jsonl import JsonlSink
from aerovis.sources.base import FrameSelection
from aerovis.sources.video import VideoSource

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detect_throughput import _PEAK_WRAPPER, render_clip
from seed000_loop import red_mask

SCRATCH = Path(tempfile.gettempdir())


def bare_loop_annotated(path: Path) -> int:
    """Detect, draw and encode inline, as a hand-written OpenCV + PyAV script would."""
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    out = SCRATCH / "aerovis-bench-bare.mp4"
    container = av.open(str(out), mode="w", format="mp4")
    stream = container.add_stream("libx264", rate=Fraction(30), options=FILE_OPTIONS)
    stream.width, stream.height, stream.pix_fmt = 1280, 720, "yuv420p"
    count = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        cnts = cv2.findContours(red_mask(image), cv2.RETR_EXTERNAL,
                                cv2.CHAIN_APPROX_SIMPLE)[-2]
        if cnts:
            c = max(cnts, key=cv2.contourArea)
            (x, y), radius = cv2.minEnclosingCircle(c)
            bx, by, bw, bh = cv2.boundingRect(c)
            cv2.rectangle(image, (bx, by), (bx + bw, by + bh), (0, 215, 255), 2)
            cv2.circle(image, (int(x), int(y)), int(radius), (0, 215, 255), 2)
            cv2.putText(image, "obstacle", (bx, by - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                        (0, 215, 255), 2)
        frame = av.VideoFrame.from_ndarray(cv2.cvtColor(image, cv2.COLOR_BGR2YUV_I420),
                                           format="yuv420p")
        frame.pts = count
        container.mux(stream.encode(frame))
        count += 1
    container.mux(stream.encode(None))
    container.close()
    return count


def _detect(path: Path, extra_sinks: list, pipeline: str = "red-obstacle",  # type: ignore[type-arg]
            max_frames: int | None = None) -> int:
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline(pipeline)))
    selection = FrameSelection(max_frames=max_frames)
    with open(os.devnull, "w") as devnull:
        sinks = [JsonlSink(devnull), *extra_sinks]
        try:
            stats = run_detect(runner, [VideoSource(path, selection)], sinks)
        finally:
            for sink in extra_sinks:
                sink.close()
    return stats.frames


def detect_plain(path: Path) -> int:
    return _detect(path, [])


def detect_annotated_file(path: Path) -> int:
    out = SCRATCH / "aerovis-bench-annotated.mp4"
    return _detect(path, [AnnotatedVideoSink(out, rate=video_rate(path))])


def detect_annotated_half(path: Path) -> int:
    out = SCRATCH / "aerovis-bench-annotated-half.mp4"
    return _detect(path, [AnnotatedVideoSink(out, rate=video_rate(path), scale=0.5)])


#: The person pipeline is about 7x slower than red-obstacle: fewer frames keep rounds short.
PERSON_FRAMES = 150


def person_plain(path: Path) -> int:
    return _detect(path, [], pipeline="person", max_frames=PERSON_FRAMES)


def person_annotated(path: Path) -> int:
    out = SCRATCH / "aerovis-bench-person.mp4"
    return _detect(path, [AnnotatedVideoSink(out, rate=video_rate(path))], pipeline="person",
                   max_frames=PERSON_FRAMES)


def person_available() -> bool:
    try:
        load_pipeline_file(resolve_pipeline("person"))
    except Exception:  # the default model package is not installed
        return False
    return True


_STREAM_COUNTS: list[tuple[int, int]] = []


def detect_annotated_stream(path: Path) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    sink = AnnotatedStreamSink(f"udp://127.0.0.1:{port}")
    frames = _detect(path, [sink])
    _STREAM_COUNTS.append((sink.frames, sink.dropped))
    return frames


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def timed(work: Callable[[Path], int], path: Path) -> tuple[float, float]:
    """Frames per second of one run of `work`, and the process's CPU ms per frame (all
    threads: a load-independent view of what the work costs)."""
    started, cpu = time.perf_counter(), _cpu_seconds()
    frames = work(path)
    return frames / (time.perf_counter() - started), 1000 * (_cpu_seconds() - cpu) / frames


def peak_rss_mib(path: Path) -> float:
    """Peak resident memory of `aerovis detect PATH --annotate out.mp4`, MiB."""
    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-c", _PEAK_WRAPPER, "detect", str(path), "-q",
                   "--out", str(Path(tmp) / "out.jsonl"), "--annotate", str(Path(tmp) / "a.mp4")]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise SystemExit(f"aerovis detect failed ({result.returncode}): {result.stderr}")
        return int(result.stderr.split("VmHWM:")[1].split()[0]) / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    keep_freed_buffers()  # as the `aerovis` command does: every run here on the same allocator
    path = render_clip(args.frames)
    runs: dict[str, Callable[[Path], int]] = {
        "bare loop + annotate": bare_loop_annotated,
        "aerovis detect": detect_plain,
        "aerovis detect --annotate out.mp4": detect_annotated_file,
        "aerovis detect --annotate udp://": detect_annotated_stream,
        "aerovis detect --annotate-scale 0.5": detect_annotated_half,
    }
    if person_available():
        runs["person pipeline"] = person_plain
        runs["person pipeline --annotate out.mp4"] = person_annotated
    rates: dict[str, list[float]] = {name: [] for name in runs}
    cpu_ms: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(args.rounds):
        for name, job in runs.items():
            rate, cost = timed(job, path)
            rates[name].append(rate)
            cpu_ms[name].append(cost)
    print(f"clip: {path.name}, {args.frames} frames 1280x720 H.264, {os.cpu_count()} cores, "
          f"median of {args.rounds} rounds")
    medians = {name: statistics.median(values) for name, values in rates.items()}
    for name, rate in medians.items():
        print(f"  {name:<36} {rate:8.1f} frames/s  {statistics.median(cpu_ms[name]):6.2f} ms CPU "
              "a frame")
    plain = medians["aerovis detect"]
    annotated = medians["aerovis detect --annotate out.mp4"]
    print(f"  ratio with/without --annotate (file): {annotated / plain:.2f}  (goal >= 0.7)")
    print(f"  ratio with/without, --annotate-scale 0.5: "
          f"{medians['aerovis detect --annotate-scale 0.5'] / plain:.2f}")
    if "person pipeline" in medians:
        print(f"  ratio with/without, person pipeline ({PERSON_FRAMES} frames): "
              f"{medians['person pipeline --annotate out.mp4'] / medians['person pipeline']:.2f}")
    print(f"  ratio aerovis --annotate / bare loop + annotate: "
          f"{annotated / medians['bare loop + annotate']:.2f}")
    sent = [s for s, _ in _STREAM_COUNTS]
    dropped = [d for _, d in _STREAM_COUNTS]
    print(f"  live stream: {statistics.median(sent):.0f} frames sent, "
          f"{statistics.median(dropped):.0f} dropped (median of rounds; the clip is read "
          "faster than real time)")
    long_path = render_clip(args.frames * 4)
    print(f"  peak RSS with --annotate: {peak_rss_mib(path):.0f} MiB for {args.frames} frames, "
          f"{peak_rss_mib(long_path):.0f} MiB for {args.frames * 4} frames")


if __name__ == "__main__":
    main()
