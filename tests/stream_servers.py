"""Loopback helpers for the RTSP and RTMP tests: a short clip with its file run, aerovis as a
listening process, a real RTSP server (gst-rtsp-server, by the system python3) and a real
RTMP publisher (the ffmpeg program)."""

from __future__ import annotations

import functools
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from fractions import Fraction
from pathlib import Path

import av

from conftest import CLIP, frame_lines

SYSTEM_PYTHON = "/usr/bin/python3"
RTSP_SERVER = Path(__file__).with_name("rtsp_server.py")
#: The short clip: 3 s of the sample at 30 frames/s, no B-frames, a keyframe each second.
CLIP_FRAMES = 90


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing holds right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@functools.cache
def rtsp_server_missing() -> str | None:
    """Why the RTSP server cannot run here, or None when it can."""
    if not Path(SYSTEM_PYTHON).exists():
        return f"{SYSTEM_PYTHON} is absent"
    check = subprocess.run(
        [SYSTEM_PYTHON, "-c", "import gi; gi.require_version('GstRtspServer', '1.0'); "
         "from gi.repository import GstRtspServer"], capture_output=True, text=True)
    if check.returncode:
        return ("gst-rtsp-server is not installed for the system python3 (apt-get install "
                "python3-gi gir1.2-gst-rtsp-server-1.0 gstreamer1.0-plugins-good "
                "gstreamer1.0-plugins-bad)")
    return None


def ffmpeg_missing() -> str | None:
    if shutil.which("ffmpeg"):
        return None
    return "the ffmpeg program is absent (apt-get install ffmpeg)"


def write_short_clip(path: Path) -> Path:
    """The sample clip's first CLIP_FRAMES frames as a drone encodes them (H.264, no
    B-frames, a keyframe each second) in an MP4: what the servers and publishers send."""
    with av.open(str(CLIP)) as source, av.open(str(path), "w") as target:
        stream = target.add_stream("libx264", rate=30, options={
            "preset": "ultrafast", "bframes": "0", "g": "30", "x264-params": "scenecut=0"})
        stream.width, stream.height, stream.pix_fmt = 1280, 720, "yuv420p"
        for number, frame in enumerate(source.decode(video=0)):
            if number == CLIP_FRAMES:
                break
            picture = frame.reformat(format="yuv420p")
            picture.pts, picture.time_base = number, Fraction(1, 30)
            target.mux(stream.encode(picture))
        target.mux(stream.encode(None))
    return path


def file_records(clip: Path) -> list[dict]:
    """What `aerovis detect` writes for the clip read as a file: the reference."""
    result = subprocess.run([sys.executable, "-m", "aerovis", "detect", str(clip), "-q"],
                            capture_output=True, text=True, check=True, timeout=120)
    return frame_lines(result.stdout)


def _same(ours: list[dict], theirs: list[dict]) -> bool:
    return len(ours) == len(theirs) and all(
        abs(a["center"][0] - b["center"][0]) < 3 and abs(a["center"][1] - b["center"][1]) < 3
        for a, b in zip(ours, theirs, strict=True))


def agreement(records: list[dict], reference: list[dict]) -> float:
    """Share of the reference's frames whose detections a streamed record matches (frame
    i of the stream against frame i of the file; a frame that never came counts as a miss)."""
    same = sum(_same(r["detections"], reference[i]["detections"])
               for i, r in enumerate(records[:len(reference)]))
    return same / len(reference)


class Listener:
    """`aerovis detect URL` in a process, stderr read as it comes, so that a test can act
    once aerovis says it is waiting (or receiving, or reconnecting)."""

    def __init__(self, *args: str) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "aerovis", "detect", *args], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, env={**os.environ, "NO_COLOR": "1"})
        self.stderr_lines: list[str] = []
        self._changed = threading.Condition()
        self._drain = threading.Thread(target=self._read_stderr, daemon=True)
        self._drain.start()

    def _read_stderr(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            with self._changed:
                self.stderr_lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self.stderr_lines.append("")  # the end: wake whoever waits
            self._changed.notify_all()

    def wait_for(self, text: str, count: int = 1, timeout_s: float = 60) -> None:
        """Until `count` stderr lines contain `text`; fails if aerovis ends first."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while sum(text in line for line in self.stderr_lines) < count:
                seen = "".join(self.stderr_lines)
                assert not self._ended(), f"aerovis ended before {text!r}: {seen}"
                assert time.monotonic() < deadline, f"no {text!r} yet: {seen}"
                self._changed.wait(timeout=0.2)

    def _ended(self) -> bool:
        return bool(self.stderr_lines) and self.stderr_lines[-1] == ""

    def finish(self, timeout_s: float = 90) -> tuple[int, list[dict], str]:
        assert self.process.stdout is not None
        stdout = self.process.stdout.read()
        self.process.wait(timeout=timeout_s)
        self._drain.join(timeout=10)
        return (self.process.returncode, frame_lines(stdout),
                "".join(self.stderr_lines))

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)


class RtspServer:
    """tests/rtsp_server.py (gst-rtsp-server) in a process of the system python3, started
    and ready to answer when the constructor returns."""

    def __init__(self, port: int, *args: str) -> None:
        self.port = port
        self.process = subprocess.Popen([SYSTEM_PYTHON, str(RTSP_SERVER), "--port", str(port),
                                         *args], stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True)
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if line.strip() != "ready":
            self.stop()
            raise RuntimeError(f"the RTSP server did not start: {self.process.stderr.read()}")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)
        for pipe in (self.process.stdout, self.process.stderr):
            if pipe:
                pipe.close()

    def __enter__(self) -> RtspServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def publish(url: str, *inputs: str, attempts: int = 30) -> subprocess.CompletedProcess[str]:
    """`ffmpeg -re ... -f flv URL`, as a DJI app's custom RTMP stream pushes; tried again
    while the listener is not up yet (connection refused)."""
    for _ in range(attempts):
        result = subprocess.run(["ffmpeg", "-nostdin", "-v", "error", "-re", *inputs,
                                 "-f", "flv", url], capture_output=True, text=True, timeout=60)
        if "Connection refused" not in result.stderr:
            return result
        time.sleep(0.3)
    return result


def publish_later(url: str, *inputs: str) -> tuple[threading.Thread, list]:
    """`publish` on a thread; the result lands in the returned list."""
    results: list = []
    thread = threading.Thread(target=lambda: results.append(publish(url, *inputs)),
                              daemon=True)
    thread.start()
    return thread, results
