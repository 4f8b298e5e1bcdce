"""A live MPEG-TS H.264 stream of the annotated frames (`--annotate udp://HOST:PORT`).

What the seeds' `cv2.imshow` window showed the operator, over the network: `ffplay
udp://@:PORT` or VLC's `udp://@:PORT` opens it. Drawing and encoding run on a thread of
their own with a one-frame slot: when the encoder is behind, the waiting frame is replaced
by the newer one and counted as dropped, so detection never waits for the stream. UDP itself
never waits for a receiver; a slow or absent player only loses packets on its side.
Timestamps come from the wall clock, so a player shows frames at the pace they were seen.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import av

from aerovis.annotate.overlay import draw_record
from aerovis.errors import OutputError
from aerovis.frame import Frame
from aerovis.sinks.background import BackgroundWorker
from aerovis.sinks.h264 import STREAM_OPTIONS, H264Encoder
from aerovis.sinks.udp import parse_udp_target

#: MPEG-TS over UDP: seven 188-byte packets a datagram, as players expect.
_PACKET_BYTES = 1316
#: The MPEG-TS clock.
_TIME_BASE = Fraction(1, 90000)
#: Keyframe spacing and nominal rate for the encoder's rate control.
_NOMINAL_RATE = Fraction(30)


class AnnotatedStreamSink:
    """Draws, encodes and sends frames over UDP; frames the encoder cannot keep up with
    are dropped and counted (`dropped`)."""

    def __init__(self, target: str, scale: float = 1.0,
                 report: Callable[[str], None] = lambda message: None) -> None:
        host, port = parse_udp_target(target, option="--annotate")
        self.target = target
        host_text = f"[{host}]" if ":" in host else host
        try:
            self._container = av.open(f"udp://{host_text}:{port}?pkt_size={_PACKET_BYTES}",
                                      mode="w", format="mpegts",
                                      options={"flush_packets": "1", "max_delay": "0"})
        except (av.FFmpegError, OSError) as exc:
            raise OutputError(f"cannot open the annotated stream {target}: {exc}",
                              "check the address") from None
        self._encoder = H264Encoder(self._container, _NOMINAL_RATE, scale, STREAM_OPTIONS,
                                    target)
        self._report = report
        self._started: float | None = None
        self._last_pts = -1
        self._worker: BackgroundWorker[tuple[Frame, dict[str, Any]]] = BackgroundWorker(
            self._encode, policy="latest", name="aerovis-annotate-udp")
        self._closed = False
        self.send_failures = 0
        self._first_failure: str | None = None

    @property
    def frames(self) -> int:
        """Frames sent."""
        return self._encoder.frames

    @property
    def dropped(self) -> int:
        """Frames not sent because the encoder was still busy with an earlier one."""
        return self._worker.dropped

    def write_frame(self, frame: Frame, record: dict[str, Any]) -> None:
        self._worker.submit((frame, record))

    def _encode(self, item: tuple[Frame, dict[str, Any]]) -> None:
        frame, record = item
        now = time.monotonic()
        if self._started is None:
            self._started = now
        pts = max(int((now - self._started) / _TIME_BASE), self._last_pts + 1)
        self._last_pts = pts
        try:
            self._encoder.encode(draw_record(frame.image, record).image, pts, _TIME_BASE)
        except OutputError as exc:  # no route to the player for now: keep detecting
            self.send_failures += 1
            self._first_failure = self._first_failure or exc.message

    def close(self) -> None:
        """Send what the encoder holds, close the socket, and say what was sent and dropped."""
        if self._closed:
            return
        self._closed = True
        try:
            self._worker.close()
            self._encoder.finish()
        except OutputError as exc:  # the last packets had no route either
            self._first_failure = self._first_failure or exc.message
        finally:
            try:
                self._container.close()
            except OSError as exc:  # the muxer's last packets refused (a broadcast address)
                self.send_failures = max(self.send_failures, 1)
                self._first_failure = self._first_failure or (exc.strerror or str(exc))
        self._report(f"annotated stream {self.target}: {self.frames} frame(s) sent, "
                     f"{self.dropped} dropped while the encoder was busy")
        if self.send_failures:
            self._report(f"annotated stream {self.target}: sending failed for "
                         f"{self.send_failures} frame(s) ({self._first_failure})")
