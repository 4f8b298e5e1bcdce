"""Stages on worker threads: the same records in the same order, a bounded look-ahead, and a
source or stage that fails mid-way fails at the same frame as without workers."""

from __future__ import annotations

import random
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from aerovis.errors import InputError
from aerovis.frame import Frame
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner, concurrent_prefix
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.pipeline.workers import StageWorkers
from aerovis.run import run_detect
from aerovis.sources.base import FrameSelection
from aerovis.sources.images import ImageSequenceSource, natural_key
from aerovis.sources.video import VideoSource

from conftest import CLIP, SAMPLES


class Collect:
    """A sink that keeps every record."""

    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []

    def write(self, record: dict[str, Any]) -> None:
        self.records.append(record)


def records_of(pipeline: str, source: Any, threads: int) -> list[dict[str, Any]]:
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline(pipeline)))
    sink = Collect()
    stats = run_detect(runner, [source], [sink], stage_threads=threads)
    assert stats.frames == sum("event" not in r for r in sink.records)
    assert stats.events == sum("event" in r for r in sink.records)
    return sink.records


@pytest.mark.parametrize(("pipeline", "frames"), [
    ("red-obstacle-paper", 60), ("red-obstacle", 60),
    # Five times slower a frame on this clip (its floor is one frame-sized region): fewer.
    ("entry-points", 20), ("entry-points-paper", 20)])
def test_workers_give_the_records_of_a_single_thread(pipeline: str, frames: int) -> None:
    """Same process, same decoded frames: the records must be equal, in the same order."""
    selection = FrameSelection(max_frames=frames)
    alone = records_of(pipeline, VideoSource(CLIP, selection), threads=0)
    written = [r for r in alone if "event" not in r]  # the default also writes event lines
    assert len(written) == frames
    assert any(r["detections"] for r in written)
    for threads in (1, 2, 3):
        assert records_of(pipeline, VideoSource(CLIP, selection), threads) == alone


def test_workers_on_an_image_folder_keep_file_order() -> None:
    paths = sorted((SAMPLES / "facades").glob("*.jpg"), key=natural_key)

    def folder() -> ImageSequenceSource:
        return ImageSequenceSource("facades", paths, FrameSelection())

    alone = records_of("entry-points", folder(), threads=0)
    assert [r["source"] for r in alone] == [str(p) for p in paths]
    assert sum(len(r["detections"]) for r in alone) > 10
    assert records_of("entry-points", folder(), threads=2) == alone


def test_concurrent_stages_end_at_the_first_stateful_one() -> None:
    track = load_pipeline_file(resolve_pipeline("red-obstacle-track"))
    names = [stage.name for stage in track.stages]
    assert concurrent_prefix(track.stages) == names.index("track")
    person = load_pipeline_file(resolve_pipeline("person"))
    assert concurrent_prefix(person.stages) == 0  # one network, not shared across threads


class SlowBegin:
    """Stands in for a runner: `begin` takes a random time, so later frames often finish
    first; it records how far ahead of the consumer the frames were read."""

    def __init__(self, fail_at: int | None = None) -> None:
        self.fail_at = fail_at
        self.read = 0
        self.lock = threading.Lock()

    def frames(self, count: int, break_after: int | None = None) -> Iterator[Frame]:
        image = np.zeros((4, 4, 3), np.uint8)
        for index in range(count):
            if break_after is not None and index == break_after:
                raise InputError("clip.mp4: the video ended early", "re-copy it")
            with self.lock:
                self.read += 1
            yield Frame("clip.mp4", index, None, image)

    def begin(self, frame: Frame) -> Frame:
        time.sleep(random.uniform(0, 0.004))
        if frame.index == self.fail_at:
            raise ValueError(f"stage failed on frame {frame.index}")
        return frame


def test_frames_come_out_in_order_with_a_bounded_look_ahead() -> None:
    runner = SlowBegin()
    workers = StageWorkers(runner, runner.frames(200), threads=3, ahead=5)  # type: ignore[arg-type]
    seen = []
    try:
        for frame in workers:
            seen.append(frame.index)  # type: ignore[attr-defined]
            assert runner.read <= len(seen) + 5
    finally:
        workers.close()
    assert seen == list(range(200))


def test_a_source_that_breaks_hands_out_the_frames_before_it_first() -> None:
    runner = SlowBegin()
    workers = StageWorkers(runner, runner.frames(50, break_after=17), threads=2)  # type: ignore[arg-type]
    seen = []
    with pytest.raises(InputError):
        for frame in workers:
            seen.append(frame.index)  # type: ignore[attr-defined]
    workers.close()
    assert seen == list(range(17))


def test_a_failing_stage_fails_at_its_frame() -> None:
    runner = SlowBegin(fail_at=9)
    workers = StageWorkers(runner, runner.frames(50), threads=2)  # type: ignore[arg-type]
    seen = []
    with pytest.raises(ValueError, match="frame 9"):
        for frame in workers:
            seen.append(frame.index)  # type: ignore[attr-defined]
    workers.close()
    assert seen == list(range(9))


def test_a_truncated_video_keeps_its_records_with_workers(tmp_path: Path) -> None:
    cut = tmp_path / "cut.mp4"
    data = CLIP.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    failures: list[str] = []
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline("red-obstacle-paper")))
    alone, with_workers = Collect(), Collect()
    for sink, threads in ((alone, 0), (with_workers, 2)):
        stats = run_detect(runner, [VideoSource(cut, FrameSelection())], [sink],
                           fail=failures.append, stage_threads=threads)
        assert stats.read_failures
    assert len(failures) == 2 and "truncated or corrupt" in failures[1]
    assert 0 < len(with_workers.records) < 150
    assert with_workers.records == alone.records


# Runs the CLI and prints the process's own peak resident memory (VmHWM) on stderr.
_PEAK = """
import atexit, sys
def report():
    with open("/proc/self/status") as status:
        sys.stderr.write(next(line for line in status if line.startswith("VmHWM:")))
atexit.register(report)
from aerovis.cli.app import main
main(sys.argv[1:])
"""


def peak_mib(tmp_path: Path, *inputs: Path) -> float:
    out = tmp_path / "out.jsonl"
    done = subprocess.run([sys.executable, "-c", _PEAK, "detect", *map(str, inputs), "-q",
                           "--pipeline", "red-obstacle-paper", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert out.read_text().count("\n") == 150 * len(inputs)
    return int(done.stderr.split("VmHWM:")[1].split()[0]) / 1024


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux's /proc")
def test_peak_memory_does_not_grow_with_the_number_of_frames(tmp_path: Path) -> None:
    """Six times the frames (and six inputs' worth of new worker threads): the same peak
    memory within a few frames' worth (one 1280x720 frame is 2.6 MiB)."""
    once = peak_mib(tmp_path, CLIP)
    six_times = peak_mib(tmp_path, *[CLIP] * 6)
    assert six_times < once + 16, (once, six_times)


class ThreadNoting:
    """A source of blank frames that notes which thread decoded each and whether it was
    closed (its decoder released)."""

    name = "noted.mp4"

    def __init__(self, count: int) -> None:
        self.count = count
        self.threads: list[str] = []
        self.closed = False

    def expected_frames(self) -> int | None:
        return self.count

    def __iter__(self) -> Iterator[Frame]:
        image = np.zeros((8, 8, 3), np.uint8)
        try:
            for index in range(self.count):
                self.threads.append(threading.current_thread().name)
                yield Frame(self.name, index, index / 30, image)
        finally:
            self.closed = True


def test_the_workers_decode_their_frames_and_release_the_source() -> None:
    """With workers, each frame is read on the worker that runs its stages (no reader
    thread); without, on the reader thread. Either way the source is closed at the end."""
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline("red-obstacle-paper")))
    with_workers, alone = ThreadNoting(40), ThreadNoting(40)
    run_detect(runner, [with_workers], [Collect()], stage_threads=2)
    run_detect(runner, [alone], [Collect()], stage_threads=0)
    assert len(with_workers.threads) == 40
    assert all(name.startswith("aerovis-stages") for name in with_workers.threads)
    assert set(alone.threads) == {"aerovis-reader"}
    assert with_workers.closed and alone.closed


def test_a_run_stopped_early_closes_the_source_it_was_decoding() -> None:
    """Ctrl-C after a few frames: the records so far, the frames in flight dropped, and the
    source closed on the way out (a video's decoder released)."""
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline("red-obstacle-paper")))
    source, sink = ThreadNoting(10_000), Collect()
    stats = run_detect(runner, [source], [sink], stage_threads=2,
                       stop_requested=lambda: len(sink.records) >= 5)
    assert stats.interrupted and len(sink.records) == 5
    assert [r["frame"] for r in sink.records] == list(range(5))
    assert source.closed
    assert len(source.threads) <= 5 + 2 * 2  # read ahead by at most the frames in flight
