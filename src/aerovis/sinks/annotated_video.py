"""Annotated frames as an H.264 MP4 beside the JSON lines (`--annotate out.mp4`).

The file is written under a temporary name next to the target and renamed when it is
complete, so an interrupted or failed run never leaves a truncated MP4 under the real name.
Frame times follow the source's frame indices at its frame rate: with `--stride 2` each
frame is shown twice as long and the video keeps the flight's pace.
"""

from __future__ import annotations

import contextlib
import os
from fractions import Fraction
from pathlib import Path
from typing import Any

import av

from aerovis.annotate.overlay import draw_record
from aerovis.errors import OutputError
from aerovis.frame import Frame
from aerovis.sinks.background import BackgroundWorker
from aerovis.sinks.h264 import FILE_OPTIONS, H264Encoder

#: Frames of a live stream have no container rate; this one is the common drone camera's.
DEFAULT_RATE = Fraction(30)


def video_rate(path: Path) -> Fraction:
    """The average frame rate of a video file, as FFmpeg reads it (30 if it has none)."""
    try:
        with av.open(str(path)) as container:
            rate = container.streams.video[0].average_rate
    except (av.FFmpegError, IndexError, OSError):
        return DEFAULT_RATE
    return Fraction(rate) if rate else DEFAULT_RATE


class AnnotatedVideoSink:
    """Draws each record on its frame and encodes it into one MP4 file."""

    def __init__(self, path: Path, rate: Fraction = DEFAULT_RATE, scale: float = 1.0) -> None:
        self.path = path
        self._partial = path.with_name(f".{path.name}.partial")
        try:
            self._partial.open("wb").close()  # FFmpeg opens the file late; fail before frame 1
            self._container = av.open(str(self._partial), mode="w", format="mp4")
        except (av.FFmpegError, OSError) as exc:
            raise OutputError(f"cannot write annotated video {path}: {_reason(exc)}",
                              "check that its folder exists and is writable") from None
        self._time_base = 1 / rate
        self._encoder = H264Encoder(self._container, rate, scale, FILE_OPTIONS, str(path))
        self._first_index: int | None = None
        self._last_pts = -1
        self._worker: BackgroundWorker[tuple[Frame, dict[str, Any]]] = BackgroundWorker(
            self._encode, policy="wait", name="aerovis-annotate-mp4")
        self._closed = False

    @property
    def frames(self) -> int:
        return self._encoder.frames

    def write_frame(self, frame: Frame, record: dict[str, Any]) -> None:
        self._worker.submit((frame, record))

    def _encode(self, item: tuple[Frame, dict[str, Any]]) -> None:
        frame, record = item
        if self._first_index is None:
            self._first_index = frame.index
        pts = max(frame.index - self._first_index, self._last_pts + 1)
        self._last_pts = pts
        self._encoder.encode(draw_record(frame.image, record).image, pts, self._time_base)

    def close(self) -> None:
        """Finish the file and give it its name (also after an error or Ctrl-C)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._worker.close()
            self._encoder.finish()
        finally:
            self._container.close()
        if self._encoder.frames == 0:
            with contextlib.suppress(OSError):
                self._partial.unlink()
            return
        try:
            os.replace(self._partial, self.path)
        except OSError as exc:
            raise OutputError(f"cannot write annotated video {self.path}: {exc.strerror}",
                              "check that the path is not a folder and is writable") from None


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc)
