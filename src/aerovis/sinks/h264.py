"""H.264 encoding of BGR frames through PyAV, shared by the annotated MP4 and the live stream.

OpenCV's `VideoWriter` cannot be told the codec's options, and its H.264 depends on how
OpenCV was built; PyAV's FFmpeg carries libx264. Frames go to YUV 4:2:0 with OpenCV's
`cvtColor` (vectorised, releases the GIL) rather than FFmpeg's scaler. The picture size is
fixed by the first frame (scaled, rounded down to even numbers as 4:2:0 needs); a later frame
of another size (a live stream that changed resolution) is resized to it.
"""

from __future__ import annotations

import os
from fractions import Fraction
from typing import Any

import av
import cv2
import numpy as np

from aerovis.errors import OutputError


def _encoder_threads() -> str:
    """One x264 thread on two cores or fewer, where the sink's worker already runs beside the
    detect loop and more threads only compete with it (measured: 254 against 320 frames/s);
    x264's own choice (0) where there are cores to spare."""
    return "1" if (os.cpu_count() or 1) <= 2 else "0"


#: Options for a file: x264's fastest preset.
FILE_OPTIONS = {"preset": "ultrafast", "crf": "23", "threads": _encoder_threads()}
#: Options for a live stream: no B-frames, no lookahead, a keyframe every second with its
#: parameter sets, so a player that joins late starts within a second.
STREAM_OPTIONS = {"preset": "ultrafast", "tune": "zerolatency", "bframes": "0",
                  "threads": _encoder_threads(), "repeat-headers": "1"}


def output_size(width: int, height: int, scale: float) -> tuple[int, int]:
    """The encoded size for frames of `width` x `height` shrunk by `scale` (even, >= 2)."""
    return max(2, int(width * scale) // 2 * 2), max(2, int(height * scale) // 2 * 2)


class H264Encoder:
    """Encodes BGR images into one video stream of an open PyAV output container."""

    def __init__(self, container: Any, rate: Fraction, scale: float,
                 options: dict[str, str], where: str) -> None:
        self._container = container
        self._rate = rate
        self._scale = scale
        self._options = options
        self._where = where
        self._stream: Any = None
        self.size: tuple[int, int] | None = None
        self.frames = 0

    def _open_stream(self, image: np.ndarray, time_base: Fraction) -> None:
        height, width = image.shape[:2]
        self.size = output_size(width, height, self._scale)
        options = dict(self._options)
        options.setdefault("g", str(max(1, round(float(self._rate)))))
        stream = self._container.add_stream("libx264", rate=self._rate, options=options)
        stream.width, stream.height = self.size
        stream.pix_fmt = "yuv420p"
        stream.time_base = time_base
        stream.codec_context.time_base = time_base
        self._stream = stream

    def encode(self, image: np.ndarray, pts: int, time_base: Fraction) -> None:
        """Encode one frame at `pts` (in `time_base` units, strictly increasing)."""
        if self._stream is None:
            self._open_stream(image, time_base)
        assert self.size is not None
        width, height = self.size
        if image.shape[1] != width or image.shape[0] != height:
            image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
        yuv = cv2.cvtColor(image, cv2.COLOR_BGR2YUV_I420)
        frame = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        frame.pts = pts
        frame.time_base = time_base
        self._mux(self._stream.encode(frame))
        self.frames += 1

    def finish(self) -> None:
        """Flush the encoder's delayed frames into the container."""
        if self._stream is not None:
            self._mux(self._stream.encode(None))

    def _mux(self, packets: list[Any]) -> None:
        try:
            self._container.mux(packets)
        except OSError as exc:
            raise OutputError(f"cannot write {self._where}: {exc.strerror or exc}",
                              "check the free space and that the folder is writable") from None
