"""`--jobs N` keeps N cores busy: one-core workers for many tasks, the cores shared out among
fewer tasks, a one-core worker that decodes inline with no threads of its own, and the CPU
each input cost in the manifest. Records never depend on the thread plan."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import av
import pytest

from aerovis.batch import chunks
from aerovis.batch.chunks import auto_chunk_frames
from aerovis.batch.inputs import InputItem
from aerovis.batch.local import LocalEngine, available_cores, cores_per_worker
from aerovis.batch.settings import RunSettings
from aerovis.batch.tasks import Task, TaskOutcome
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.run import run_detect
from aerovis.sources.video import VideoSource

from conftest import CLIP, SAMPLES, load_sample_script, read_jsonl

TRACKS = SAMPLES / "tracks-crossing.mp4"
STATELESS = "red-obstacle-paper"


@pytest.mark.parametrize(("free", "waiting", "cores"), [
    (2, 20, 1), (2, 2, 1), (2, 1, 2), (4, 2, 2), (4, 3, 1), (3, 1, 3), (1, 5, 1), (0, 4, 0),
])
def test_a_new_worker_gets_one_core_unless_fewer_tasks_wait(free: int, waiting: int,
                                                            cores: int) -> None:
    assert cores_per_worker(free, waiting) == cores


def test_the_thread_plan_of_one_core_and_of_more() -> None:
    settings = RunSettings.of(STATELESS)
    one = settings.for_cores(1)
    assert (one.opencv_threads, one.stage_threads, one.read_ahead_frames,
            one.decoder_threads) == (1, 0, 0, 1)
    two = settings.for_cores(2)
    assert two.opencv_threads == 2 and two.stage_threads == 2 and two.read_ahead_frames > 0
    # The thread plan never changes records, so it is not part of the fingerprint.
    assert one.fingerprint() == two.fingerprint() == settings.fingerprint()


class _ThreadRecorder:
    """A sink that keeps the records and the names of the threads alive at each write."""

    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []
        self.threads: set[str] = set()

    def write(self, record: dict[str, Any]) -> None:
        self.records.append(record)
        self.threads.update(thread.name for thread in threading.enumerate())


def test_a_one_core_worker_decodes_inline_and_writes_what_the_plain_run_writes() -> None:
    settings = RunSettings.of(STATELESS).for_cores(1)
    runner = PipelineRunner(settings.load_pipeline())
    lean = _ThreadRecorder()
    run_detect(runner, [VideoSource(CLIP, settings.selection,
                                    decoder_threads=settings.decoder_threads)], [lean],
               stage_threads=settings.stage_threads, prefetch_depth=settings.read_ahead_frames)
    plain = _ThreadRecorder()
    run_detect(runner, [VideoSource(CLIP, settings.selection)], [plain])
    assert lean.records and lean.records == plain.records
    assert not any(name.startswith(("aerovis-reader", "aerovis-stages"))
                   for name in lean.threads), lean.threads
    # the plain run decodes on its stage workers (each the frame it runs stages on)
    assert any(name.startswith("aerovis-stages") for name in plain.threads), plain.threads


def _run_engine(engine: LocalEngine, tasks: list[Task]) -> tuple[list[int], list[TaskOutcome]]:
    for task in tasks:
        engine.submit(task)
    outcomes: list[TaskOutcome] = []
    cores: list[int] = []
    deadline = time.monotonic() + 120
    while engine.busy() and time.monotonic() < deadline:
        outcomes += [e for e in engine.poll(0.2) if isinstance(e, TaskOutcome)]
        cores = max(cores, engine.worker_cores(), key=len)
    return cores, outcomes


def _task(number: int, video: Path, folder: Path) -> Task:
    item = InputItem(str(video), "video", (video,), video)
    return Task(number, item, destination=str(folder / f"{number}.jsonl"))


def test_jobs_2_runs_one_core_workers_for_many_inputs_and_one_two_core_worker_for_one(
        tmp_path: Path) -> None:
    settings = RunSettings.of(STATELESS, max_frames=15)
    many = LocalEngine(settings, 2)
    try:
        cores, outcomes = _run_engine(many, [_task(i, CLIP, tmp_path) for i in range(3)])
    finally:
        many.close()
    assert cores == [1, 1]
    assert sorted(o.task_id for o in outcomes if o.status == "done") == [0, 1, 2]
    single = LocalEngine(settings, 2)
    try:
        cores, outcomes = _run_engine(single, [_task(9, CLIP, tmp_path)])
    finally:
        single.close()
    assert cores == [2]
    assert [o.status for o in outcomes] == ["done"]
    expected = read_jsonl(tmp_path / "0.jsonl")
    assert len(expected) == 15
    for number in (1, 2, 9):  # whatever the worker's threads, the same records
        assert read_jsonl(tmp_path / f"{number}.jsonl") == expected
    assert all(o.cpu_seconds > 0 for o in outcomes)


def test_the_manifest_says_what_cpu_each_input_cost(cli, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = cli("detect", CLIP, TRACKS, "-p", STATELESS, "--out-dir", out, "--jobs", "2",
                 "--max-frames", "30", "-q")
    assert result.code == 0, result.stderr
    for entry in read_jsonl(out / "manifest.jsonl"):
        assert entry["status"] == "done"
        # The decoding and the stages of 30 frames of 1280x720 cost CPU; a one-core worker
        # cannot spend much more CPU than its wall time (start-up and probing are outside).
        assert 0 < entry["cpu_seconds"] <= entry["seconds"] * 1.5 + 0.05


def test_without_jobs_a_batch_asks_for_every_core(cli, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import aerovis.cli.detect as detect

    asked: list[int] = []

    def record(request: Any, *args: Any) -> Any:
        asked.append(request.jobs)
        return real(request, *args)

    real = detect.run_batch
    monkeypatch.setattr(detect, "run_batch", record)
    assert cli("detect", CLIP, "--out-dir", tmp_path / "a", "--max-frames", "2", "-q").code == 0
    assert cli("detect", CLIP, "--out-dir", tmp_path / "b", "--max-frames", "2", "-q",
               "--jobs", "1").code == 0
    assert asked == [available_cores(), 1]


def test_batch_clips_have_the_keyframes_they_ask_for(tmp_path: Path) -> None:
    """A piece must start mid-file: the renderer's keyframe interval has to reach x264."""
    render_batch = load_sample_script("render_batch")
    path = render_batch.render_clip(tmp_path / "k.mp4", 60, seed=612, keyint=20, bframes=2,
                                    scale=0.25)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        keyframes = [i for i, packet in enumerate(container.demux(stream))
                     if packet.is_keyframe and packet.size]
    assert keyframes[:3] == [0, 20, 40]


@pytest.mark.parametrize(("selected", "cores", "frames"), [
    ([1800], 2, 450), ([1800], 4, 300), ([90] * 20, 2, 450), ([108000, 108000, 54000], 8, 16875),
    ([100], 2, 300), ([], 2, 300),
])
def test_auto_pieces_are_two_a_core_and_never_short(selected: list[int], cores: int,
                                                    frames: int) -> None:
    assert auto_chunk_frames(selected, cores) == frames


def test_chunk_frames_auto_splits_and_joins_to_the_sequential_run(
        cli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    render_batch = load_sample_script("render_batch")
    clip = render_batch.render_clip(tmp_path / "long.mp4", 120, seed=613, keyint=20,
                                    bframes=2, scale=0.5)
    monkeypatch.setattr(chunks, "MIN_AUTO_PIECE_FRAMES", 20)  # a short clip still splits
    out = tmp_path / "out"
    result = cli("detect", clip, "-p", STATELESS, "--out-dir", out, "--jobs", "2",
                 "--chunk-frames", "auto")
    assert result.code == 0, result.stderr
    assert "--chunk-frames auto: pieces of 30 frames" in result.stderr
    assert read_jsonl(out / "manifest.jsonl")[0]["chunks"] == 4
    plain = tmp_path / "plain.jsonl"
    assert cli("detect", clip, "-p", STATELESS, "--out", plain, "-q").code == 0
    assert read_jsonl(out / "long.jsonl") == read_jsonl(plain)


@pytest.mark.parametrize("value", ["0", "-3", "many", "1.5"])
def test_chunk_frames_must_be_a_count_or_auto(cli, tmp_path: Path, value: str) -> None:
    result = cli("detect", CLIP, "--out-dir", tmp_path / "o", "--chunk-frames", value)
    assert result.code == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert lines[0].startswith("aerovis: error: --chunk-frames must be at least 1, or auto")
    assert not (tmp_path / "o").exists()
