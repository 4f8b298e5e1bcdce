"""Batch runs (`--out-dir`, `--jobs`, `--resume`, `--chunk-frames`, `--engine ray`).

Outputs are checked against the sequential run of the same input on the same machine in the
same test (same decoder, same frames: the records must be equal), the manifest against the
files, and every mistake against its one line and exit code.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from terminal import run_on_terminal

from aerovis.batch.chunks import plan_pieces
from aerovis.batch.inputs import InputItem
from aerovis.batch.naming import assign_names
from aerovis.sources.base import FrameSelection

from conftest import CLIP, IMAGES, REPO, SAMPLES, load_sample_script, read_jsonl

SLOW = REPO / "tests" / "slow.yaml"
TRACKS = SAMPLES / "tracks-crossing.mp4"
#: A pipeline without state across frames (the default tracks, and chunking refuses it).
STATELESS = "red-obstacle-paper"


def _sequential(cli, tmp_path: Path, *args: str | Path) -> list[dict[str, Any]]:
    out = tmp_path / f"seq-{len(list(tmp_path.iterdir()))}.jsonl"
    result = cli("detect", *args, "--out", out, "-q")
    assert result.code == 0, result.stderr
    return read_jsonl(out)


def _manifest(folder: Path) -> dict[str, dict[str, Any]]:
    return {entry["input"]: entry for entry in read_jsonl(folder / "manifest.jsonl")}


def _one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("aerovis: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.fixture(scope="module")
def long_clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 180-frame clip with a keyframe every 25 frames and B-frames, so that pieces start
    mid-GOP and after B-frames (seed 611, not one the renders were tuned on)."""
    render_batch = load_sample_script("render_batch")
    folder = tmp_path_factory.mktemp("long")
    return render_batch.render_clip(folder / "long.mp4", 180, seed=611, keyint=25, bframes=3,
                                    scale=0.5)


# --- --out-dir and --jobs ---------------------------------------------------------------------

def test_out_dir_writes_one_file_per_input_equal_to_sequential_runs(cli, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = cli("detect", CLIP, TRACKS, IMAGES, "--out-dir", out, "--jobs", "2")
    assert result.code == 0, result.stderr
    assert result.stdout == ""
    assert "3 input(s): 3 done" in result.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["images.jsonl", "manifest.jsonl", "red-obstacle.jsonl",
                     "tracks-crossing.jsonl"]
    manifest = _manifest(out)
    for source, name in ((CLIP, "red-obstacle.jsonl"), (TRACKS, "tracks-crossing.jsonl"),
                         (IMAGES, "images.jsonl")):
        records = read_jsonl(out / name)
        assert records == _sequential(cli, tmp_path, source)
        entry = manifest[str(source)]
        assert entry["status"] == "done" and entry["error"] is None
        assert entry["output"] == name
        frames = [r for r in records if "event" not in r]  # the default writes events too
        assert entry["frames"] == len(frames)
        assert entry["detections"] == sum(len(r["detections"]) for r in frames)
        assert entry["output_bytes"] == (out / name).stat().st_size
        assert entry["path"] == os.path.abspath(source)
        if source.is_file():
            assert entry["size"] == source.stat().st_size
            assert entry["mtime"] == source.stat().st_mtime
        assert entry["seconds"] > 0 and entry["worker_peak_rss_mib"] > 50


def test_names_collide_and_are_resolved_deterministically(tmp_path: Path) -> None:
    def item(path: str) -> InputItem:
        p = tmp_path / path
        return InputItem(str(p), "video", (p,), p)

    items = [item("day1/a.mp4"), item("day2/a.mp4"), item("day1/a.mov"), item("b.mp4"),
             item("x/day1/c.mp4"), item("y/day1/c.mp4")]
    names = assign_names(items, {})
    assert [names[i.key()] for i in items] == [
        "day1--a.mp4.jsonl", "day2--a.mp4.jsonl", "a.mov.jsonl", "b.jsonl",
        "x--day1--c.mp4.jsonl", "y--day1--c.mp4.jsonl"]
    assert assign_names(list(reversed(items)), {}) == names
    # A name a manifest gave an input stays; names of inputs not in this run are not reused.
    kept = assign_names(items[:1], {items[0].key(): "old.jsonl"}, reserved=["b.jsonl"])
    assert kept == {items[0].key(): "old.jsonl"}
    assert assign_names([items[3]], {}, reserved=["b.jsonl"])[items[3].key()] == "b.mp4.jsonl"


def test_colliding_inputs_get_their_own_files(cli, tmp_path: Path) -> None:
    for folder in ("day1", "day2"):
        (tmp_path / folder).mkdir()
        shutil.copy(CLIP, tmp_path / folder / "flight.mp4")
    out = tmp_path / "out"
    result = cli("detect", tmp_path / "day1" / "flight.mp4", tmp_path / "day2" / "flight.mp4",
                 "--out-dir", out, "--max-frames", "5", "-q")
    assert result.code == 0, result.stderr
    assert (out / "day1--flight.mp4.jsonl").is_file()
    assert (out / "day2--flight.mp4.jsonl").is_file()


def test_a_failing_input_does_not_stop_the_others(cli, tmp_path: Path) -> None:
    data = CLIP.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    out = tmp_path / "out"
    result = cli("detect", cut, CLIP, tmp_path / "missing.mp4", "--out-dir", out, "--jobs", "2")
    assert result.code == 3
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 2, result.stderr
    assert any("cut.mp4" in e and "truncated or corrupt" in e for e in errors)
    assert any("missing.mp4" in e and "no such file" in e for e in errors)
    assert "1 done, 2 failed" in result.stderr
    manifest = _manifest(out)
    assert manifest[str(CLIP)]["status"] == "done"
    assert manifest[str(cut)]["status"] == "failed"
    assert "truncated or corrupt" in manifest[str(cut)]["error"]
    assert not (out / "cut.jsonl").exists()  # never a complete-looking file
    kept = read_jsonl(out / ".cut.jsonl.partial")  # the records before the break, hidden
    assert kept and kept == _sequential_partial(cli, cut)


def _sequential_partial(cli, path: Path) -> list[dict[str, Any]]:
    result = cli("detect", path, "-q")
    assert result.code == 3
    return result.records


# --- --resume ---------------------------------------------------------------------------------

def test_resume_skips_done_inputs_and_redoes_changed_ones(cli, tmp_path: Path) -> None:
    inputs = []
    for name in ("a", "b", "c"):
        shutil.copy(CLIP, tmp_path / f"{name}.mp4")
        inputs.append(tmp_path / f"{name}.mp4")
    out = tmp_path / "out"
    args = ["detect", *inputs, "--out-dir", out, "--max-frames", "20", "--jobs", "2"]
    assert cli(*args).code == 0
    first = {p.name: p.stat().st_mtime_ns for p in out.glob("*.jsonl")}
    expected = read_jsonl(out / "c.jsonl")

    again = cli(*args, "--resume")
    assert again.code == 0, again.stderr
    assert "3 skipped (done before)" in again.stderr
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.jsonl")
            if p.name != "manifest.jsonl"} == {k: v for k, v in first.items()
                                                if k != "manifest.jsonl"}

    os.utime(inputs[1], ns=(time.time_ns(), time.time_ns()))  # b changed
    with (out / "c.jsonl").open("ab") as handle:  # c's output damaged
        handle.write(b'{"cut')
    third = cli(*args, "--resume")
    assert third.code == 0, third.stderr
    assert "2 done" in third.stderr and "1 skipped" in third.stderr
    assert read_jsonl(out / "c.jsonl") == expected
    entries = read_jsonl(out / "manifest.jsonl")
    assert len(entries) == 3 and all(e["status"] == "done" for e in entries)

    changed = cli(*args[:-2], "--max-frames", "10", "--resume")  # other options: all redone
    assert changed.code == 0
    assert "3 input(s) done before are redone" in changed.stderr
    assert len(read_jsonl(out / "a.jsonl")) == 10


def test_resume_ignores_a_manifest_line_cut_short(cli, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert cli("detect", CLIP, "--out-dir", out, "--max-frames", "3", "-q").code == 0
    with (out / "manifest.jsonl").open("ab") as handle:
        handle.write(b'{"path": "/x", "inp')  # a kill in the middle of an append
    result = cli("detect", CLIP, "--out-dir", out, "--max-frames", "3", "--resume")
    assert result.code == 0, result.stderr
    assert "cut short" in result.stderr and "1 skipped" in result.stderr
    assert len(read_jsonl(out / "manifest.jsonl")) == 1


# --- --chunk-frames ---------------------------------------------------------------------------

def test_pieces_cover_the_selection() -> None:
    pieces = plan_pieces(FrameSelection(7, 3, 40), 180, 9)
    assert [p.first for p in pieces] == [7, 34, 61, 88, 115]
    assert [p.selection.max_frames for p in pieces] == [9, 9, 9, 9, 4]
    assert [p.end for p in pieces] == [34, 61, 88, 115, None]
    assert len(plan_pieces(FrameSelection(), 100, 100)) == 1


@pytest.mark.parametrize("options", [[], ["--start", "7", "--stride", "3", "--max-frames", "40"]],
                         ids=["every frame", "start stride max"])
def test_chunked_video_equals_the_sequential_run(cli, tmp_path: Path, long_clip: Path,
                                                 options: list[str]) -> None:
    out = tmp_path / "out"
    chunk = "45" if not options else "9"
    pipeline = ["-p", STATELESS]  # the default tracks: no chunking
    result = cli("detect", long_clip, "--out-dir", out, "--jobs", "2", "--chunk-frames", chunk,
                 *pipeline, *options)
    assert result.code == 0, result.stderr
    assert "redoing it in one piece" not in result.stderr  # the seeks were exact
    entry = _manifest(out)[str(long_clip)]
    assert entry["chunks"] == (4 if not options else 5)
    chunked = read_jsonl(out / "long.jsonl")
    assert chunked == _sequential(cli, tmp_path, long_clip, *pipeline, *options)
    assert [r["frame"] for r in chunked][:3] == ([0, 1, 2] if not options else [7, 10, 13])
    assert not list(out.glob(".*"))  # no pieces or partial files left


def test_chunking_refuses_a_pipeline_with_state(cli, tmp_path: Path) -> None:
    result = cli("detect", TRACKS, "-p", "red-obstacle-track", "--out-dir", tmp_path / "o",
                 "--chunk-frames", "50")
    assert result.code == 2
    assert "keeps state from frame to frame (track" in _one_error_line(result.stderr)
    assert not (tmp_path / "o").exists()


# --- signals and dying workers ----------------------------------------------------------------

def _batch_process(args: list[str | Path], cwd: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "NO_COLOR": "1"}
    return subprocess.Popen([sys.executable, "-m", "aerovis", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(predicate, timeout_s: float = 60.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.05)


def _workers_of(pid: int) -> list[int]:
    """The spawned worker processes of the driver `pid` (children running spawn_main)."""
    workers: list[int] = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        if parent == pid and b"spawn_main" in cmdline:
            workers.append(int(entry.name))
    return workers


def _slow_inputs(tmp_path: Path, count: int) -> list[Path]:
    paths = []
    for i in range(count):
        shutil.copy(CLIP, tmp_path / f"in{i}.mp4")
        paths.append(tmp_path / f"in{i}.mp4")
    return paths


def _started(out: Path) -> bool:
    return any(p.stat().st_size > 0 for p in out.glob(".*.partial")) if out.is_dir() else False


def test_sigterm_stops_the_workers_and_marks_inputs_interrupted(tmp_path: Path) -> None:
    inputs = _slow_inputs(tmp_path, 3)
    out = tmp_path / "out"
    process = _batch_process(["detect", *inputs, "-p", SLOW, "--out-dir", out, "--jobs", "2"],
                             tmp_path)
    _wait_for(lambda: _started(out))
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143, stderr
    assert "Traceback" not in stderr
    entries = read_jsonl(out / "manifest.jsonl")
    assert len(entries) == 3
    assert {e["status"] for e in entries} <= {"interrupted", "done"}
    assert any(e["status"] == "interrupted" for e in entries)
    for entry in entries:
        final = out / entry["output"]
        assert final.exists() == (entry["status"] == "done")
    for partial in out.glob(".*.partial"):  # whatever was kept ends with a whole line
        assert partial.read_bytes().endswith(b"\n") or partial.stat().st_size == 0
    assert not _workers_of(process.pid) if Path(f"/proc/{process.pid}").exists() else True


def test_a_killed_worker_fails_its_input_only(tmp_path: Path) -> None:
    inputs = _slow_inputs(tmp_path, 4)
    out = tmp_path / "out"
    process = _batch_process(["detect", *inputs, "-p", SLOW, "--out-dir", out, "--jobs", "2",
                              "--max-frames", "60"], tmp_path)
    _wait_for(lambda: _started(out))
    workers = _workers_of(process.pid)
    assert workers
    os.kill(workers[0], signal.SIGKILL)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 3, stderr
    entries = read_jsonl(out / "manifest.jsonl")
    statuses = sorted(e["status"] for e in entries)
    assert statuses == ["done", "done", "done", "failed"], stderr
    failed = next(e for e in entries if e["status"] == "failed")
    assert "worker process died (killed by signal 9 (SIGKILL))" in failed["error"]
    assert "Traceback" not in stderr
    assert len([line for line in stderr.splitlines() if "error" in line]) == 1


# --- bad inputs -------------------------------------------------------------------------------

BAD = [
    ("--out-dir is a file", ["{clip}", "--out-dir", "afile"], 3, "is a file, not a folder"),
    ("--out-dir not writable", ["{clip}", "--out-dir", "/proc/self/aerovis-out"], 3,
     "cannot create --out-dir"),
    ("--out-dir read-only", ["{clip}", "--out-dir", "/proc/self"], 3, "is not writable"),
    ("--jobs -1", ["{clip}", "--out-dir", "o", "--jobs", "-1"], 2,
     "--jobs must be a number of cores, 0 or more"),
    ("--jobs word", ["{clip}", "--out-dir", "o", "--jobs", "many"], 2, "--jobs must be"),
    ("--chunk-frames 0", ["{clip}", "--out-dir", "o", "--chunk-frames", "0"], 2,
     "--chunk-frames must be at least 1"),
    ("--chunk-frames on images", ["{images}", "--out-dir", "o", "--chunk-frames", "10"], 2,
     "--chunk-frames splits videos"),
    ("--chunk-frames on a live stream", ["udp://127.0.0.1:5999", "--out-dir", "o",
                                         "--chunk-frames", "10"], 2, "is a live stream"),
    ("live stream in a batch", ["udp://@:5998", "--out-dir", "o"], 2, "is a live stream"),
    ("rtp stream in a batch", ["rtp://@:5998", "--out-dir", "o"], 2, "is a live stream"),
    ("a name not UTF-8", ["b\udcff.png", "--out-dir", "o"], 3, "is not valid UTF-8"),
    ("--resume without --out-dir", ["{clip}", "--resume"], 2, "--resume needs --out-dir"),
    ("--jobs without --out-dir", ["{clip}", "--jobs", "2"], 2, "--jobs needs --out-dir"),
    ("--out with --out-dir", ["{clip}", "--out-dir", "o", "--out", "x.jsonl"], 2,
     "give --out or --out-dir, not both"),
    ("--annotate with --out-dir", ["{clip}", "--out-dir", "o", "--annotate", "x.mp4"], 2,
     "aerovis annotate INPUT DIR/NAME.jsonl"),
    ("same file twice", ["{clip}", "./clip.mp4", "--out-dir", "o"], 2, "both read the file"),
    ("a symlink to an input", ["{clip}", "link.mp4", "--out-dir", "o"], 2,
     "both read the file"),
    ("--ray-address without ray", ["{clip}", "--out-dir", "o", "--ray-address", "auto"], 2,
     "--ray-address needs --engine ray"),
    ("unknown engine", ["{clip}", "--out-dir", "o", "--engine", "spark"], 2, "unknown --engine"),
]


@pytest.mark.parametrize(("argv", "code", "message"), [case[1:] for case in BAD],
                         ids=[case[0] for case in BAD])
def test_bad_batch_input(cli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                         argv: list[str], code: int, message: str) -> None:
    shutil.copy(CLIP, tmp_path / "clip.mp4")
    (tmp_path / "link.mp4").symlink_to("clip.mp4")
    (tmp_path / "afile").write_text("not a folder\n")
    monkeypatch.chdir(tmp_path)
    args = [a.format(clip="clip.mp4", images=IMAGES) for a in argv]
    result = cli("detect", *args)
    assert result.code == code, result.stderr
    assert message in _one_error_line(result.stderr)
    assert result.stdout == ""
    assert not (tmp_path / "o").exists()  # refused before anything was written


@pytest.mark.parametrize("name", ["v.jsonl", "manifest.jsonl"])
def test_an_input_where_the_out_dir_writes_is_refused_and_kept(cli, tmp_path: Path,
                                                               name: str) -> None:
    """A video named like an output, inside --out-dir: the run would delete it (v.jsonl is
    written as v.jsonl) or write the manifest over it."""
    out = tmp_path / "out"
    out.mkdir()
    video = out / name
    shutil.copy(CLIP, video)
    result = cli("detect", video, "--out-dir", out)
    assert result.code == 2, result.stderr
    assert f"is where --out-dir writes {name}" in _one_error_line(result.stderr)
    assert video.read_bytes() == CLIP.read_bytes()
    assert sorted(p.name for p in out.iterdir()) == [name]


def test_a_corrupt_manifest_is_refused_and_left_alone(cli, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    corrupt = b'{"path": "/a", "status": "done"}\nnot json at all\n{"x": 1}\n'
    (out / "manifest.jsonl").write_bytes(corrupt)
    result = cli("detect", CLIP, "--out-dir", out, "--resume")
    assert result.code == 2
    line = _one_error_line(result.stderr)
    assert "manifest.jsonl line 1 is not a manifest entry" in line and "corrupt" in line
    assert (out / "manifest.jsonl").read_bytes() == corrupt
    assert sorted(p.name for p in out.iterdir()) == ["manifest.jsonl"]


@pytest.mark.parametrize("output, reason", [
    ("/tmp/abs.jsonl", "output: String should match pattern"),
    ("sub/../../escape.jsonl", "output: String should match pattern"),
    ("other.jsonl", "is hidden or another input's"),
    (None, "JSON nested too deep"),
])
def test_resume_refuses_a_manifest_that_writes_elsewhere(cli, tmp_path: Path, output,
                                                          reason: str) -> None:
    """--resume takes each input's output name from the manifest: one that leaves the
    folder, or is another input's, would write there; a line nested too deep is no entry."""
    out = tmp_path / "out"
    second = tmp_path / "second.mp4"
    shutil.copy(CLIP, second)
    assert cli("detect", CLIP, second, "--out-dir", out, "--max-frames", "2", "-q").code == 0
    manifest = out / "manifest.jsonl"
    entries = [json.loads(line) for line in manifest.read_text().splitlines()]
    if output is None:
        text = "".join(json.dumps(e) + "\n" for e in entries) + "[" * 100_000 + "\n"
    else:
        entries[0]["output"] = entries[1]["output"] if output == "other.jsonl" else output
        text = "".join(json.dumps(e) + "\n" for e in entries)
    manifest.write_text(text)
    before = sorted(p.name for p in out.iterdir())
    result = cli("detect", CLIP, second, "--out-dir", out, "--max-frames", "2", "--resume")
    assert result.code == 2, result.stderr
    line = _one_error_line(result.stderr)
    assert reason in line and "corrupt" in line, line
    assert manifest.read_text() == text and sorted(p.name for p in out.iterdir()) == before
    assert not (tmp_path / "escape.jsonl").exists()


def test_engine_ray_without_ray_names_the_pip_command(cli, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    result = cli("detect", CLIP, "--out-dir", tmp_path / "o", "--engine", "ray")
    assert result.code == 2
    assert "pip install 'aerovis[ray]'" in _one_error_line(result.stderr)


def test_an_unreachable_ray_address_exits_4_in_bounded_time(cli, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    started = time.monotonic()
    result = cli("detect", CLIP, "--out-dir", tmp_path / "o", "--engine", "ray",
                 "--ray-address", f"127.0.0.1:{port}")
    assert result.code == 4, result.stderr
    assert "cannot reach the Ray cluster at 127.0.0.1" in _one_error_line(result.stderr)
    assert time.monotonic() - started < 30
    assert not (tmp_path / "o" / "manifest.jsonl").exists()  # nothing was recorded


# --- Ray ------------------------------------------------------------------------------------

def test_ray_engine_writes_what_local_workers_write(cli, tmp_path: Path,
                                                    long_clip: Path) -> None:
    pytest.importorskip("ray")
    local, remote = tmp_path / "local", tmp_path / "ray"
    args = ["detect", CLIP, TRACKS, long_clip, "-p", STATELESS, "--chunk-frames", "60",
            "--jobs", "2"]
    assert cli(*args, "--out-dir", local, "-q").code == 0
    env = {**os.environ, "NO_COLOR": "1"}
    done = subprocess.run([sys.executable, "-m", "aerovis", *map(str, args), "--out-dir",
                           str(remote), "--engine", "ray"], capture_output=True, text=True,
                          env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    names = sorted(p.name for p in local.glob("*.jsonl"))
    assert names == sorted(p.name for p in remote.glob("*.jsonl"))
    for name in names:
        if name != "manifest.jsonl":
            assert read_jsonl(remote / name) == read_jsonl(local / name), name
    keep = ("path", "input", "output", "status", "size", "mtime", "frames", "detections",
            "output_bytes", "chunks", "settings")
    strip = [{k: e[k] for k in keep} for e in read_jsonl(local / "manifest.jsonl")]
    assert sorted(strip, key=json.dumps) == sorted(
        ({k: e[k] for k in keep} for e in read_jsonl(remote / "manifest.jsonl")), key=json.dumps)


# --- progress ---------------------------------------------------------------------------------

def test_progress_is_one_bar_on_a_terminal(tmp_path: Path) -> None:
    import re

    env = {k: v for k, v in os.environ.items() if k != "NO_COLOR"}
    code, stdout, raw = run_on_terminal(
        ["detect", str(CLIP), str(TRACKS), "--out-dir", str(tmp_path / "out"), "--jobs", "2"],
        {**env, "COLUMNS": "100", "TERM": "xterm-256color"}, timeout_s=180)
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", raw)
    assert code == 0, text
    assert stdout == ""
    assert re.search(r"inputs .*[012]/2 .*\d+ frames .*frames/s", text), text
    assert "aerovis: progress:" not in text  # the plain lines are for logs only
    assert "2 input(s): 2 done" in text


def test_progress_in_a_log_is_plain_lines_and_quiet_is_silent(cli, tmp_path: Path,
                                                             monkeypatch) -> None:
    monkeypatch.setenv("AEROVIS_PROGRESS_INTERVAL_S", "0.01")
    result = cli("detect", CLIP, "--out-dir", tmp_path / "a", "--jobs", "0")
    assert result.code == 0
    progress = [line for line in result.stderr.splitlines()
                if line.startswith("aerovis: progress: ")]
    assert progress and all(" inputs, " in line and "frames/s" in line for line in progress)
    quiet = cli("detect", CLIP, "--out-dir", tmp_path / "b", "-q")
    assert quiet.code == 0 and quiet.stderr == "" and quiet.stdout == ""
    assert read_jsonl(tmp_path / "a" / "red-obstacle.jsonl") == read_jsonl(
        tmp_path / "b" / "red-obstacle.jsonl")


def test_a_glob_gives_one_input_per_video_and_one_for_its_images(cli, tmp_path: Path) -> None:
    shots = tmp_path / "shots"
    shots.mkdir()
    for image in sorted(IMAGES.iterdir())[:2]:
        shutil.copy(image, shots / image.name)
    shutil.copy(CLIP, shots / "clip.mp4")
    result = cli("detect", f"{shots}/*", "--out-dir", tmp_path / "out", "--max-frames", "3",
                 "-q")
    assert result.code == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "out").glob("*.jsonl")) == [
        "clip.jsonl", "manifest.jsonl", "shots.jsonl"]
    assert len(read_jsonl(tmp_path / "out" / "shots.jsonl")) == 2
