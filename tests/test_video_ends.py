"""Where a video file ends: a complete file whose container overstates its frame count is
read to its end with exit 0 (an MP4 cut without re-encoding, a TS with a radio dropout); a
file cut or damaged before its end still exits 3 with the records before the break."""

from __future__ import annotations

import json
import shutil
import subprocess
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np
import pytest

FPS = 30
TICKS = 90_000  # MPEG-TS's clock


def _frame(index: int) -> np.ndarray:
    image = np.full((120, 160, 3), 90, np.uint8)
    cv2.circle(image, (20 + index % 120, 60), 12, (30, 30, 200), -1)
    return image


def _clip(path: Path, indices: list[int], container_format: str | None = None) -> None:
    """Frames `indices` of a 30 fps clip, each at its own time: missing indices are gaps in
    the timestamps, as frames dropped on a radio link leave them."""
    with av.open(str(path), mode="w", format=container_format) as container:
        stream = container.add_stream("libx264", rate=FPS)
        stream.width, stream.height, stream.pix_fmt = 160, 120, "yuv420p"
        stream.time_base = Fraction(1, TICKS)
        for index in indices:
            frame = av.VideoFrame.from_ndarray(_frame(index), format="bgr24")
            frame.pts, frame.time_base = index * TICKS // FPS, Fraction(1, TICKS)
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))


def _frames(result) -> list[int]:
    return [json.loads(line)["frame"] for line in result.stdout.splitlines()]


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture
def dropout_ts(tmp_path: Path) -> Path:
    """90 frames of 3 s, with the second second lost: OpenCV guesses 89 frames from the
    duration, 60 come."""
    path = tmp_path / "dropout.ts"
    _clip(path, [i for i in range(90) if not 30 <= i < 60], "mpegts")
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) > 80  # the overstated count
    capture.release()
    return path


def test_a_stream_with_a_dropout_is_complete(cli, dropout_ts: Path) -> None:
    result = cli("detect", dropout_ts, "-p", "red-obstacle-paper", "-q")
    assert result.code == 0, result.stderr
    assert _frames(result) == list(range(60))
    # With --stride the frames skipped are where the read stands too: the last one kept
    # (frame 40, 2.33 s of 3) is short of the end, the last one read is not.
    strided = cli("detect", dropout_ts, "-p", "red-obstacle-paper", "-q", "--stride", "20")
    assert strided.code == 0, strided.stderr
    assert _frames(strided) == [0, 20, 40]


def test_a_split_batch_of_it_matches_the_whole_run(cli, dropout_ts: Path,
                                                   tmp_path: Path) -> None:
    whole = cli("detect", dropout_ts, "-p", "red-obstacle-paper", "-q")
    out = tmp_path / "out"
    result = cli("detect", dropout_ts, "-p", "red-obstacle-paper", "--out-dir", out,
                 "--jobs", "2", "--chunk-frames", "20")
    assert result.code == 0, result.stderr
    assert "no frame processed" not in result.stderr  # a piece past the end is no --start
    assert "redoing it in one piece" in result.stderr  # the pieces did not tile the video
    assert _lines(out / "dropout.jsonl") == [json.loads(x) for x in whole.stdout.splitlines()]
    assert [m["status"] for m in _lines(out / "manifest.jsonl")] == ["done"]


def test_a_clip_cut_before_its_end_is_still_truncated(cli, tmp_path: Path) -> None:
    whole = tmp_path / "whole.mkv"
    _clip(whole, list(range(90)), "matroska")
    cut = tmp_path / "cut.mkv"
    data = whole.read_bytes()
    cut.write_bytes(data[: len(data) // 2])  # the header keeps the whole clip's duration
    result = cli("detect", cut, "-p", "red-obstacle-paper", "-q")
    assert result.code == 3
    assert "truncated or corrupt" in result.stderr.strip().splitlines()[-1]
    assert 10 < len(_frames(result)) < 80  # the records before the break


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="needs the ffmpeg command")
def test_an_mp4_cut_without_re_encoding_is_complete(cli, tmp_path: Path) -> None:
    source = tmp_path / "long.mp4"
    _clip(source, list(range(120)))
    trimmed = tmp_path / "trimmed.mp4"
    # Cut at 2 s between keyframes: the edit list hides the frames before the cut, which
    # the container's frame count still holds.
    subprocess.run(["ffmpeg", "-v", "error", "-ss", "2.0", "-i", str(source), "-c", "copy",
                    str(trimmed)], check=True, timeout=60)
    capture = cv2.VideoCapture(str(trimmed), cv2.CAP_FFMPEG)
    count = capture.get(cv2.CAP_PROP_FRAME_COUNT)
    read = 0
    while capture.grab():
        read += 1
    capture.release()
    result = cli("detect", trimmed, "-p", "red-obstacle-paper", "-q")
    assert result.code == 0, result.stderr
    assert len(_frames(result)) == read and read < 100
    if count <= read:
        pytest.skip(f"this FFmpeg counts the trimmed file right ({count:g} frames)")


def test_an_animated_gif_in_a_glob_is_a_video(cli, tmp_path: Path) -> None:
    image = pytest.importorskip("PIL.Image", reason="Pillow writes the GIF")
    gif = tmp_path / "loop.gif"
    pictures = [image.fromarray(cv2.cvtColor(_frame(i), cv2.COLOR_BGR2RGB)) for i in range(4)]
    pictures[0].save(gif, save_all=True, append_images=pictures[1:], duration=100, loop=0)
    result = cli("detect", str(tmp_path / "*.gif"), "-p", "red-obstacle-paper", "-q")
    assert result.code == 0, result.stderr
    assert _frames(result) == [0, 1, 2, 3]


def test_a_recording_without_video_says_so(cli, tmp_path: Path) -> None:
    audio = tmp_path / "radio.mp4"
    with av.open(str(audio), mode="w") as container:
        stream = container.add_stream("aac", rate=8000)
        for index in range(5):
            frame = av.AudioFrame.from_ndarray(np.zeros((1, 1024), np.float32), format="fltp",
                                               layout="mono")
            frame.sample_rate, frame.pts = 8000, index * 1024
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
    result = cli("detect", audio, "-q")
    assert result.code == 3
    assert result.stderr.strip() == (f"aerovis: error: {audio}: has no video stream (it holds "
                                     "only audio); give the recording with the camera's video "
                                     "in it")
