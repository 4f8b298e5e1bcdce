"""Live video from a TCP server: a raw H.264 or H.265 byte stream, or the AR.Drone 2.0's
PaVE-framed H.264 on `tcp://192.168.1.1:5555` (`--framing pave`).

aerovis connects as a client (retrying a refused connection until `--timeout`), looks at
the first bytes to check that they are what the options say (PaVE headers or not, H.264 or
H.265 parameter sets), then hands raw streams to FFmpeg's demuxer through a file-like
reader and PaVE frames, one access unit each, straight to the decoder with the drone's
timestamps.
"""

from __future__ import annotations

import re
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

from aerovis.errors import InputError, StreamError, UsageError
from aerovis.sources.access_units import Unit, UnitContainer
from aerovis.sources.base import FrameSelection
from aerovis.sources.live import LiveSource, Policy, StreamUnavailable
from aerovis.sources.nal import CODECS, FFMPEG_NAME, CodecSniffer, nal_units
from aerovis.sources.pave import (
    CODEC_H264,
    CODEC_NAMES,
    MIN_HEADER_BYTES,
    SIGNATURE,
    NotPave,
    parse_header,
)

if TYPE_CHECKING:
    from av.container import InputContainer

FRAMINGS: tuple[str, ...] = ("raw", "pave")
#: Bytes looked at before the stream is handed on: enough for a keyframe's parameter sets
#: or a PaVE header, however the sender cut its writes.
PEEK_BYTES = 65536
_POLL_S = 0.2
_RETRY_S = 0.5
_URL = re.compile(r"tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>\d{1,5})/?")
#: A short probe, as for UDP: the first frame comes out without waiting for a second's
#: worth of stream.
_DEMUXER_OPTIONS = {"probesize": "32768", "analyzeduration": "100000", "flags": "low_delay"}


@dataclass(frozen=True)
class TcpAddress:
    host: str
    port: int


def parse_tcp_url(text: str) -> TcpAddress:
    """`tcp://HOST:PORT` (a name, an IPv4 address or a bracketed IPv6 address)."""
    match = _URL.fullmatch(text)
    if not match:
        raise UsageError(f"malformed stream URL {text!r}",
                         "write tcp://HOST:PORT, e.g. tcp://192.168.1.1:5555 (AR.Drone 2.0)")
    port = int(match["port"])
    if not 1 <= port <= 65535:
        raise UsageError(f"port {port} in {text!r} is outside 1..65535")
    return TcpAddress(match["host"].strip("[]"), port)


class TcpSource(LiveSource):
    """A TCP video server: raw H.264/H.265, or PaVE frames (`framing="pave"`)."""

    scheme = "tcp"

    def __init__(
        self, url: str, codec: str = "h264", framing: str = "raw", policy: Policy = "latest",
        timeout_s: float = 10.0, reconnect: int = 0,
        status: Callable[[str], None] = lambda message: None,
        selection: FrameSelection | None = None,
    ) -> None:
        super().__init__(url, policy, timeout_s, reconnect, status, selection)
        if codec not in CODECS:
            raise UsageError(f"unknown --codec {codec!r}", "use h264 or h265")
        if framing not in FRAMINGS:
            raise UsageError(f"unknown --framing {framing!r}", "use raw or pave")
        if framing == "pave" and codec != "h264":
            raise UsageError("--framing pave carries H.264 only", "drop --codec h265")
        self.address = parse_tcp_url(url)
        self.codec = codec
        self.framing = framing
        self.format_hint = (f"check that the server sends {codec.upper()}"
                            + (" in PaVE frames" if framing == "pave" else ""))
        #: Frame numbers the drone's PaVE headers skipped (frames it dropped itself).
        self.skipped_by_sender = 0
        self.resyncs = 0
        #: The last connection was closed by the server before it sent a byte.
        self._closed_on_peek = False

    def open_failed(self, error: OSError) -> Exception:
        return InputError(f"cannot connect to {self.name}: {error.strerror or error}")

    def stream_report(self) -> list[str]:
        notes = []
        if self.skipped_by_sender:
            notes.append(f"PaVE: the drone skipped {self.skipped_by_sender} frame number(s)")
        if self.resyncs:
            notes.append(f"PaVE: {self.resyncs} damaged header(s), skipped to the next one")
        return notes

    def open_stream(self, timeout_s: float) -> tuple[InputContainer | None, int]:
        import av

        deadline = time.monotonic() + timeout_s
        sock = self._connect(deadline)
        if sock is None:
            return None, 0
        try:
            start = self._peek(sock, deadline)
            if not start:
                sock.close()
                if self._closed_on_peek:  # told if no later connection sends anything
                    self.unreachable = ("the server accepted the connection and closed it "
                                        "without sending anything")
                return None, 0
            if self.framing == "pave":
                begin = self._check_pave(start)
                units = self._pave_units(sock, bytearray(start[begin:]), timeout_s)
                container = UnitContainer(self.codec, units, Fraction(1, 1000),
                                          on_close=sock.close)
                return container, 0  # type: ignore[return-value]
            self._check_raw(start)
            # Bytes that never make a picture (no start code in them) would keep FFmpeg's
            # demuxer reading for as long as they come: the feed ends at --timeout.
            reader = _SocketReader(_Feed(sock, bytearray(start), timeout_s,
                                         lambda: self.should_stop() or self.pictures_stalled(),
                                         self._server_closed))
            return av.open(reader, format=FFMPEG_NAME[self.codec],
                           options=dict(_DEMUXER_OPTIONS)), 0
        except BaseException:
            sock.close()
            raise

    def _server_closed(self) -> None:
        self.end_reason = "the server closed the connection (the stream ended)"

    # connecting and checking --------------------------------------------------------
    def _connect(self, deadline: float) -> socket.socket | None:
        """A connected socket, retrying a refused or unreachable server until `deadline`;
        None (and `unreachable` says why) when it never accepted."""
        host, port = self.address.host, self.address.port
        while not self.should_stop():
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                sock = socket.create_connection((host, port), timeout=min(left, 5.0))
            except socket.gaierror as exc:
                # As RTSP reports it: this attempt cannot reach the stream (exit 4 when none
                # is left), whether the name is mistyped or the network that resolves it is
                # down, which a later attempt may find up.
                raise StreamUnavailable(f"unknown host {host!r} ({exc.strerror})",
                                        "check the address and the network; --reconnect N "
                                        "keeps trying") from None
            except OSError as exc:
                self.unreachable = (f"cannot connect: {exc.strerror or exc} (nothing accepts "
                                    f"TCP connections on {host}:{port})")
                time.sleep(min(_RETRY_S, max(0.0, deadline - time.monotonic())))
                continue
            self.unreachable = self.end_reason = None
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return sock
        return None

    def _peek(self, sock: socket.socket, deadline: float) -> bytes:
        """The first bytes: until a PaVE header or parameter set shows, PEEK_BYTES came,
        the server closed, or `deadline`."""
        data = bytearray()
        sniffer = CodecSniffer()
        self._closed_on_peek = False
        while len(data) < PEEK_BYTES and not self.should_stop():
            left = deadline - time.monotonic()
            if left <= 0:
                break
            sock.settimeout(min(left, _POLL_S))
            try:
                chunk = sock.recv(PEEK_BYTES - len(data))
            except TimeoutError:
                continue
            if not chunk:
                self._closed_on_peek = True
                break
            data += chunk
            if SIGNATURE in data and len(data) >= MIN_HEADER_BYTES:
                break
            sniffer = CodecSniffer()
            sniffer.see_annex_b(bytes(data))
            if sniffer.looks_like() is not None:
                break
        return bytes(data)

    def _check_pave(self, start: bytes) -> int:
        """Where the first PaVE header starts; a stream without one is refused."""
        begin = start.find(SIGNATURE)
        if begin < 0:
            raw = nal_units(start[:4096])
            what = (" (it looks like a raw H.264/H.265 stream: drop --framing pave)"
                    if raw else "")
            raise StreamError(f"{self.name}: no PaVE header in the first {len(start)} bytes"
                              f"{what}", "--framing pave is for the AR.Drone 2.0's port 5555")
        return begin

    def _check_raw(self, start: bytes) -> None:
        if start.startswith(SIGNATURE):
            raise StreamError(f"{self.name}: the stream is in PaVE frames (an AR.Drone 2.0)",
                              "give --framing pave")
        sniffer = CodecSniffer()
        sniffer.see_annex_b(start)
        seen = sniffer.looks_like()
        if seen is not None and seen != self.codec:
            raise StreamError(f"{self.name}: the stream is {seen.upper()}, not "
                              f"{self.codec.upper()}", f"give --codec {seen}")

    # PaVE frames --------------------------------------------------------------------
    def _pave_units(self, sock: socket.socket, buffer: bytearray,
                    timeout_s: float) -> Iterator[Unit]:
        """One access unit per PaVE frame, with the drone's timestamp (ms) as its time."""
        feed = _Feed(sock, buffer, timeout_s, self.should_stop, self._server_closed)
        last_number: int | None = None
        damaged = False
        while feed.fill(MIN_HEADER_BYTES):
            try:
                header = parse_header(bytes(buffer[:MIN_HEADER_BYTES]))
            except NotPave:
                self.resyncs += 1
                damaged = True
                feed.skip_to(SIGNATURE)
                continue
            if header.codec != CODEC_H264:
                raise StreamError(
                    f"{self.name}: the drone sends {CODEC_NAMES.get(header.codec, 'codec')}"
                    f" ({header.codec}) in its PaVE frames, not H.264",
                    "set the AR.Drone 2.0's video codec to H.264 (video:video_codec 129 or "
                    "131)",
                )
            size = header.header_size + (header.payload_size if header.has_payload else 0)
            if not feed.fill(size):
                return
            payload = bytes(buffer[header.header_size:size])
            del buffer[:size]
            if not header.has_payload:
                continue
            if last_number is not None and header.frame_number > last_number + 1:
                self.skipped_by_sender += header.frame_number - last_number - 1
            last_number = header.frame_number
            yield Unit(payload, header.timestamp_ms, damaged)
            damaged = False


class _Feed:
    """Fills a buffer from a socket; ends (False) when the server closes, the stream is
    quiet for `timeout_s`, or the run stops."""

    def __init__(self, sock: socket.socket, buffer: bytearray, timeout_s: float,
                 should_stop: Callable[[], bool],
                 on_closed: Callable[[], None] = lambda: None) -> None:
        self.sock, self.buffer, self.timeout_s, self.should_stop = (sock, buffer, timeout_s,
                                                                     should_stop)
        self.on_closed = on_closed
        sock.settimeout(_POLL_S)

    def fill(self, size: int) -> bool:
        heard = time.monotonic()
        while len(self.buffer) < size:
            if self.should_stop() or time.monotonic() - heard >= self.timeout_s:
                return False
            try:
                chunk = self.sock.recv(max(65536, size - len(self.buffer)))
            except TimeoutError:
                continue
            except OSError:
                self.on_closed()
                return False
            if not chunk:
                self.on_closed()
                return False
            self.buffer += chunk
            heard = time.monotonic()
        return True

    def skip_to(self, marker: bytes) -> None:
        """Drop bytes up to the next `marker` after the first byte (or all but a tail
        that may hold its start)."""
        found = self.buffer.find(marker, 1)
        del self.buffer[:found if found > 0 else max(1, len(self.buffer) - len(marker) + 1)]


class _SocketReader:
    """A file-like object over a socket for FFmpeg's demuxer: the peeked bytes first, then
    what arrives; end of file when the server closes or the stream is quiet."""

    def __init__(self, feed: _Feed) -> None:
        self._feed = feed

    def read(self, size: int = -1) -> bytes:
        buffer = self._feed.buffer
        if not buffer:
            self._feed.fill(1)
        count = len(buffer) if size < 0 else min(size, len(buffer))
        data = bytes(buffer[:count])
        del buffer[:count]
        return data

    def close(self) -> None:
        self._feed.sock.close()
