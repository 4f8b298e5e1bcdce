"""Helpers for tests of live inputs with real senders: aerovis in a process that says when it
listens, and comparing its records with a file run of the same clip."""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
import threading
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import pytest

from conftest import CLIP, frame_lines


def need(tool: str) -> str:
    """The path of a command-line tool, or skip the test with the reason."""
    path = shutil.which(tool)
    if path is None:
        pytest.skip(f"{tool} is not installed (apt-get install ffmpeg gstreamer1.0-tools "
                    "gstreamer1.0-plugins-good gstreamer1.0-plugins-bad)")
    return path


class Aerovis:
    """`aerovis detect ARGS` in a process; `wait_until_listening` returns once it says it
    is waiting for its input (datagrams sent before that are gone)."""

    def __init__(self, *args: str) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "aerovis", "detect", *args], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, env={**os.environ, "NO_COLOR": "1"},
        )
        self.stderr_lines: list[str] = []
        self._waiting = threading.Event()
        self._drain = threading.Thread(target=self._read_stderr, daemon=True)
        self._drain.start()

    def _read_stderr(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self.stderr_lines.append(line)
            if "waiting for " in line:
                self._waiting.set()
        self._waiting.set()

    def wait_until_listening(self) -> None:
        assert self._waiting.wait(timeout=60)
        time.sleep(0.3)  # the status line comes just before the socket is bound

    def finish(self) -> tuple[int, list[dict[str, Any]], str]:
        assert self.process.stdout is not None
        stdout = self.process.stdout.read()
        self.process.wait(timeout=120)
        self._drain.join(timeout=10)
        return (self.process.returncode, frame_lines(stdout),
                "".join(self.stderr_lines))


def same_detections(ours: list[dict], theirs: list[dict], tolerance_px: float = 3.0) -> bool:
    """The same detections, centres within `tolerance_px` (the stream was re-encoded)."""
    return len(ours) == len(theirs) and all(
        abs(a["center"][0] - b["center"][0]) < tolerance_px
        and abs(a["center"][1] - b["center"][1]) < tolerance_px
        for a, b in zip(ours, theirs, strict=True)
    )


def agreement(records: list[dict], file_records: list[dict], fps: float = 30.0,
              t0: float = 0.0) -> float:
    """Share of stream records whose detections match the file's frame at the same time
    (`t` - `t0`, in frames of the clip, cycling through it)."""
    assert records
    same = 0
    for record in records:
        index = round((record["t"] - t0) * fps) % len(file_records)
        same += same_detections(record["detections"], file_records[index]["detections"])
    return same / len(records)


@functools.lru_cache(maxsize=8)
def file_run(path: str) -> list[dict[str, Any]]:
    """The records of a file run with the default pipeline (once per path and session)."""
    result = subprocess.run([sys.executable, "-m", "aerovis", "detect", path, "-q"],
                            capture_output=True, text=True, check=True, timeout=300)
    return frame_lines(result.stdout)


def read_frames(path: Path) -> list:
    """Every frame of a video, decoded."""
    with av.open(str(path)) as container:
        return [f.to_ndarray(format="bgr24") for f in container.decode(video=0)]


def encode_clip(path: Path, codec: str, frames: int) -> Path:
    """The first `frames` frames of the sample clip as an MP4 a drone's encoder could have
    written: no B-frames, a keyframe a second."""
    images = read_frames(CLIP)[:frames]
    with av.open(str(path), "w") as container:
        if codec == "h264":
            stream = container.add_stream("libx264", rate=30, options={
                "preset": "ultrafast", "tune": "zerolatency", "g": "30",
                "x264-params": "scenecut=0"})
        else:
            stream = container.add_stream("libx265", rate=30, options={
                "preset": "ultrafast", "x265-params":
                "keyint=30:min-keyint=30:scenecut=0:bframes=0:log-level=error"})
        stream.width, stream.height, stream.pix_fmt = 1280, 720, "yuv420p"
        for number, image in enumerate(images):
            frame = av.VideoFrame.from_ndarray(image, format="bgr24")
            frame.pts, frame.time_base = number, Fraction(1, 30)
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode(None):
            container.mux(packet)
    return path
