"""Batch runs at scale: many files on N workers, one long video in pieces, Ray against local.

Every measurement runs the batch driver in this process (the code `aerovis detect --out-dir`
runs, minus argument parsing), with the `red-obstacle` pipeline's detection stages (its
tracks and events left out, see `detection_pipeline`) on clips rendered once by
`samples/render_batch.py` (1280x720 H.264, cached in benchmarks/out/batch/). Rounds alternate
the runs being compared, so both see the same load; the median is reported. Beside each
aerovis ratio is the same ratio for a bare OpenCV loop (decode + seed 000's algorithm) run in
one and in two processes on the same files: what this machine can give two workers at most.

    python benchmarks/batch.py [--only w,b,c,d] [--rounds 3] [--clips 20] [--clip-frames 90]
                               [--long-frames 1800] [--chunk-frames 300]

(w) one batch worker's cores: the worker's own task code on frames of the long video, with its
    one-core plan (decoding inline) and with a reader thread, pinned to one core (as
    `taskset -c 0` does) and free to use both: CPU a frame, wall a frame, cores used;
(b) 20 short clips, --jobs 2 against --jobs 1 (goal >= 1.7x), and what a user compares:
    `aerovis detect CLIPS... --out ALL` (one process, all its threads) against
    `--out-dir D --jobs 2`, both as command lines (start-up included);
(c) one long video, --chunk-frames K with --jobs 2, against one process (goal >= 1.6x), in
    this process and as command lines;
(d) Ray with 2 CPUs against --jobs 2 on (b)'s clips (goal >= 0.85x), with and without the
    private Ray instance's start-up;
and the peak resident memory of each worker (from the manifest) and of the driver.
(a) and (e), one process's speed, belong to benchmarks/detect_throughput.py and
benchmarks/entry_points.py (the `perf` work); `bench_a` here is a short version of (a).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import multiprocessing
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import yaml
from seed000_loop import largest_red

from aerovis.allocator import keep_freed_buffers
from aerovis.batch.chunks import auto_chunk_frames
from aerovis.batch.driver import BatchDriver, BatchRequest
from aerovis.batch.engine import Engine
from aerovis.batch.inputs import InputItem
from aerovis.batch.local import LocalEngine
from aerovis.batch.settings import RunSettings
from aerovis.batch.tasks import Task, run_task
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

def bare_loop(path: str, decoder_threads: int | None = None) -> int:
    """Decode and seed 000's algorithm, inline, as a hand-written script would (FFmpeg's own
    choice of decoder threads unless told)."""
    params = [] if decoder_threads is None else [cv2.CAP_PROP_N_THREADS, decoder_threads]
    capture = cv2.VideoCapture(path, cv2.CAP_FFMPEG, params)
    count = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        largest_red(image)
        count += 1
    return count


def cpu_seconds() -> float:
    """CPU time of this process and of its ended children (workers, once joined)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def bare_loop_one_core(path: str) -> int:
    """The bare loop as a one-core worker runs: one FFmpeg thread, no OpenCV threads."""
    cv2.setNumThreads(1)
    return bare_loop(path, decoder_threads=1)


def bare_processes(paths: list[Path], processes: int, one_core: bool = False) -> float:
    """Seconds for the bare loop over every file, in one or more spawned processes (this
    process for one; `one_core`: each with one decoder thread and no OpenCV threads)."""
    started = time.perf_counter()
    if processes == 1 and not one_core:
        for path in paths:
            bare_loop(str(path))
    else:
        with multiprocessing.get_context("spawn").Pool(processes) as pool:
            pool.map(bare_loop_one_core if one_core else bare_loop, [str(p) for p in paths],
                     chunksize=1)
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
    WORKER_CORES.append(sum(e.cpu_seconds or 0.0 for e in result.entries)
                        / sum(e.seconds for e in result.entries))
    return seconds, [e.worker_peak_rss_mib or 0.0 for e in result.entries]


def cli_seconds(*args: str | Path) -> float:
    """Wall seconds of `aerovis detect ARGS -q` as a command line (its start-up included)."""
    command = [sys.executable, "-m", "aerovis", "detect", *map(str, args), "-p", PIPELINE, "-q"]
    started = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started


def cli_plain(paths: list[Path]) -> float:
    """`aerovis detect FILES... --out ALL.jsonl`: one process, the inputs one after another."""
    with tempfile.TemporaryDirectory() as folder:
        return cli_seconds(*paths, "--out", Path(folder) / "all.jsonl")


def cli_batch(paths: list[Path], *options: str) -> float:
    """`aerovis detect FILES... --out-dir D OPTIONS`."""
    with tempfile.TemporaryDirectory() as folder:
        return cli_seconds(*paths, "--out-dir", Path(folder) / "out", *options)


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
#: Cores a worker kept busy in each batch_run: its CPU over its wall time, from the manifest.
WORKER_CORES: list[float] = []


def _worker_probe(path: str, frames: int, read_ahead: int, pin: bool) -> tuple[float, float, int]:
    """In a spawned process: one task as a batch worker runs it (`run_task`, the one-core plan,
    or that plan with `read_ahead` frames decoded on a reader thread); wall and CPU seconds."""
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)} if pin else cores)
    try:
        return _worker_task(path, frames, read_ahead)
    finally:
        os.sched_setaffinity(0, cores)


def _worker_task(path: str, frames: int, read_ahead: int) -> tuple[float, float, int]:
    settings = RunSettings.of(PIPELINE, max_frames=frames).for_cores(1)
    settings = dataclasses.replace(settings, read_ahead_frames=read_ahead)
    cv2.setNumThreads(settings.opencv_threads)
    keep_freed_buffers()
    video = Path(path)
    item = InputItem(video.name, "video", (video,), video)
    with tempfile.TemporaryDirectory() as folder:
        run_task(settings, Task(0, item, destination=str(Path(folder) / "warm.jsonl")),
                 lambda *report: None)  # the pipeline and the first frames, untimed
        outcome = run_task(settings, Task(1, item, destination=str(Path(folder) / "o.jsonl")),
                           lambda *report: None)
    if outcome.status != "done":
        raise SystemExit(f"worker probe failed: {outcome.error}")
    return outcome.seconds, outcome.cpu_seconds, outcome.frames


def bench_w(path: Path, frames: int, rounds: int) -> None:
    """(w) one worker's cores, decoding inline against a reader thread, on 1 and 2 cores."""
    context = multiprocessing.get_context("spawn")
    runs: dict[tuple[int, bool], list[tuple[float, float, int]]] = {}
    with context.Pool(1) as pool:  # one worker process, its affinity restored after a probe
        for _ in range(rounds):
            for read_ahead in (0, 4):
                for pin in (True, False):
                    runs.setdefault((read_ahead, pin), []).append(
                        pool.apply(_worker_probe, (str(path), frames, read_ahead, pin)))
    for (read_ahead, pin), measured in runs.items():
        wall = _median([m[0] / m[2] for m in measured]) * 1000
        cpu = _median([m[1] / m[2] for m in measured]) * 1000
        plan = "inline (the worker's plan)" if read_ahead == 0 else "reader thread"
        where = "pinned to 1 core" if pin else f"free on {len(os.sched_getaffinity(0))} cores"
        print(f"(w) one worker, {plan:26s} {where:18s}: wall {wall:.2f} ms a frame, CPU "
              f"{cpu:.2f} ms a frame, {cpu / wall:.2f} cores, {1000 / wall:.1f} frames/s")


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
    """(b) many short clips: --jobs 2 against --jobs 1, and the bare loop's 2 vs 1; then the
    command lines a user compares: the plain sequential run against --out-dir --jobs 2."""
    one, two, bare1, bare2, peaks, cpu1, cpu2 = [], [], [], [], [], [], []
    cores1, cores2, lean1, lean2, plain, jobs2 = [], [], [], [], [], []
    for _ in range(rounds):
        seconds, _ = batch_run(clips, 1)
        one.append(seconds)
        cpu1.append(CPU_SPENT[-1])
        cores1.append(WORKER_CORES[-1])
        seconds, peak = batch_run(clips, 2)
        two.append(seconds)
        cpu2.append(CPU_SPENT[-1])
        cores2.append(WORKER_CORES[-1])
        peaks += peak
        bare1.append(bare_processes(clips, 1))
        bare2.append(bare_processes(clips, 2))
        lean1.append(bare_processes(clips, 1, one_core=True))
        lean2.append(bare_processes(clips, 2, one_core=True))
        plain.append(cli_plain(clips))
        jobs2.append(cli_batch(clips, "--jobs", "2"))
    frames = sum(VideoSource(p, FrameSelection()).frame_count for p in clips)
    print(f"(b) {len(clips)} clips, {frames} frames: --jobs 1 {_median(one):.2f} s "
          f"({frames / _median(one):.1f} frames/s), --jobs 2 {_median(two):.2f} s "
          f"({frames / _median(two):.1f} frames/s): speed-up {_median(one) / _median(two):.2f}x "
          f"(goal >= 1.7x); bare loop 1 process {_median(bare1):.2f} s, 2 processes "
          f"{_median(bare2):.2f} s: {_median(bare1) / _median(bare2):.2f}x; aerovis --jobs 2 / "
          f"bare 2 processes: {_median(bare2) / _median(two):.2f}")
    print(f"    CPU a frame: --jobs 1 {_median(cpu1) / frames * 1000:.2f} ms, --jobs 2 "
          f"{_median(cpu2) / frames * 1000:.2f} ms (start-up of workers included); cores a "
          f"worker kept busy: {_median(cores1):.2f} (--jobs 1), {_median(cores2):.2f} (--jobs 2)")
    print(f"    bare loop as one-core processes (1 decoder thread, no OpenCV threads): 1 process "
          f"{_median(lean1):.2f} s, 2 processes {_median(lean2):.2f} s: "
          f"{_median(lean1) / _median(lean2):.2f}x")
    print(f"    command lines: `aerovis detect CLIPS --out ALL` {_median(plain):.2f} s "
          f"({frames / _median(plain):.1f} frames/s), `--out-dir D --jobs 2` "
          f"{_median(jobs2):.2f} s ({frames / _median(jobs2):.1f} frames/s): "
          f"{_median(plain) / _median(jobs2):.2f}x")
    return peaks


def bench_c(path: Path, chunk_frames: int, rounds: int) -> list[float]:
    """(c) one long video: --chunk-frames with --jobs 2 against the plain one-process run."""
    single, chunked, bare1, peaks, cpu_single, cpu_chunked = [], [], [], [], [], []
    cores, plain, pieces, auto = [], [], [], []
    for _ in range(rounds):
        cpu_before = cpu_seconds()
        single.append(one_process(path))
        cpu_single.append(cpu_seconds() - cpu_before)
        seconds, peak = batch_run([path], 2, chunk_frames=chunk_frames)
        chunked.append(seconds)
        cpu_chunked.append(CPU_SPENT[-1])
        cores.append(WORKER_CORES[-1])
        peaks += peak
        bare1.append(bare_processes([path], 1))
        plain.append(cli_plain([path]))
        pieces.append(cli_batch([path], "--jobs", "2", "--chunk-frames", str(chunk_frames)))
        auto.append(cli_batch([path], "--jobs", "2", "--chunk-frames", "auto"))
    frames = VideoSource(path, FrameSelection()).frame_count
    print(f"(c) {path.name}, {frames} frames: one process {_median(single):.2f} s "
          f"({frames / _median(single):.1f} frames/s), --chunk-frames {chunk_frames} --jobs 2 "
          f"{_median(chunked):.2f} s ({frames / _median(chunked):.1f} frames/s): speed-up "
          f"{_median(single) / _median(chunked):.2f}x (goal >= 1.6x); bare loop 1 process "
          f"{_median(bare1):.2f} s")
    print(f"    CPU a frame: one process {_median(cpu_single) / frames * 1000:.2f} ms "
          f"({_median(cpu_single) / _median(single):.2f} cores), in pieces "
          f"{_median(cpu_chunked) / frames * 1000:.2f} ms (workers' start-up included; a "
          f"worker kept {_median(cores):.2f} cores busy)")
    print(f"    command lines: `aerovis detect FILE --out X` {_median(plain):.2f} s, `--out-dir D "
          f"--jobs 2 --chunk-frames {chunk_frames}` {_median(pieces):.2f} s: "
          f"{_median(plain) / _median(pieces):.2f}x; `--chunk-frames auto` (pieces of "
          f"{auto_chunk_frames([frames], 2)}) {_median(auto):.2f} s: "
          f"{_median(plain) / _median(auto):.2f}x")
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
    parser.add_argument("--only", default="w,b,c,d", help="comma-separated: a, w, b, c, d")
    parser.add_argument("--worker-frames", type=int, default=600,
                        help="frames of the long video for (w)")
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
    if "w" in wanted:
        bench_w(long_clip(args.long_frames), args.worker_frames, args.rounds)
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
