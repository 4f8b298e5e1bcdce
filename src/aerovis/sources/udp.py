"""Live video over UDP: MPEG-TS or raw H.264 or H.265 (a DJI Tello sends raw H.264 to port
11111).

The reader thread and hand-over policies are `sources.live`'s; this module knows the UDP
URL, the port check and FFmpeg's UDP options.

Probing keeps what it reads: FFmpeg's `nobuffer` flag would throw away the packets read
while it works out the stream's format, which is the whole first GOP (a second of video, or
all of it for a stream whose only keyframe comes first). Probing little (a few frames) keeps
the first frame's delay short; after it the latency is the decoder's alone.
"""

from __future__ import annotations

import errno
import ipaddress
import re
import socket
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from aerovis.errors import InputError, UsageError
from aerovis.sources.base import FrameSelection
from aerovis.sources.live import POLICIES, LiveSource, Policy

if TYPE_CHECKING:
    from av.container import InputContainer

__all__ = ["POLICIES", "Policy", "StreamFormat", "UdpSource", "parse_udp_url"]

StreamFormat = Literal["auto", "h264", "h265", "mpegts"]
FORMATS: tuple[str, ...] = ("auto", "h264", "h265", "mpegts")
#: FFmpeg's demuxer for each --format (H.265 is FFmpeg's `hevc`).
_DEMUXERS = {"h264": "h264", "h265": "hevc", "mpegts": "mpegts"}
#: FFmpeg's UDP receive FIFO, in 188-byte packets: about 2.5 MB, room for bursts only.
_FIFO_PACKETS = 13000
#: Demuxer options: low delay, and a short probe whose packets are kept (no `nobuffer`).
#: 32 kB and 0.1 s are a few frames of a drone's stream: enough for the codec's parameters
#: from the SPS, little enough that the first frame comes out 0.1-0.2 s late. (At 5 Mbit/s
#: and up 32 kB may hold no MPEG-TS table: the reader then probes again, see live.py.)
DEMUXER_OPTIONS: dict[str, str] = {"flags": "low_delay", "probesize": "32768",
                                   "analyzeduration": "100000"}
_BYTES_READ = re.compile(r"Statistics: (\d+) bytes read")

_URL = re.compile(r"udp://(?P<host>@|\[[0-9A-Fa-f:.]+\]|[^:/?#@\[\]]*):(?P<port>\d{1,5})/?")


@dataclass(frozen=True)
class UdpAddress:
    """Where to listen: a local address (empty: all interfaces) and a port."""

    host: str
    port: int

    def ffmpeg_url(self) -> str:
        host = self.host or "0.0.0.0"
        if ":" in host:
            host = f"[{host}]"
        return (f"udp://{host}:{self.port}?overrun_nonfatal=1&fifo_size={_FIFO_PACKETS}"
                "&buffer_size=4194304")


def parse_udp_url(text: str, scheme: str = "udp") -> UdpAddress:
    """`udp://HOST:PORT`, `udp://@:PORT` or `udp://:PORT` (or the same with `scheme`, for
    protocols over UDP such as RTP); a bad URL is a usage error."""
    prefix = f"{scheme}://"
    match = _URL.fullmatch("udp://" + text[len(prefix):]) if text.startswith(prefix) else None
    if not match:
        raise UsageError(f"malformed stream URL {text!r}",
                         f"write {prefix}@:PORT (all interfaces) or {prefix}ADDRESS:PORT")
    port = int(match["port"])
    if not 1 <= port <= 65535:
        raise UsageError(f"port {port} in {text!r} is outside 1..65535")
    host = match["host"].strip("[]")
    host = "" if host in ("@", "") else host
    if host:
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise UsageError(f"listen address {host!r} in {text!r} is not an IP address",
                             f"use {prefix}@:PORT to listen on every interface") from None
    return UdpAddress(host=host, port=port)


def check_port_free(address: UdpAddress) -> None:
    """Refuse a port another program holds, with a clear line, before FFmpeg tries it."""
    family = socket.AF_INET6 if ":" in address.host else socket.AF_INET
    probe = socket.socket(family, socket.SOCK_DGRAM)
    try:
        probe.bind((address.host or "0.0.0.0", address.port))
    except OSError as exc:
        if exc.errno == errno.EADDRNOTAVAIL:
            raise InputError(f"cannot listen on {address.host}:{address.port}: that address "
                             "is not one of this machine's",
                             "listen on udp://@:PORT (every interface) or on a local "
                             "address") from None
        raise InputError(f"cannot listen on UDP port {address.port}: {exc.strerror}",
                         "stop the program using it or pick another port") from None
    finally:
        probe.close()


class UdpSource(LiveSource):
    """A live stream on a UDP port: MPEG-TS or raw H.264, as `--format` says or FFmpeg finds."""

    scheme = "udp"
    listens = True
    reprobes = True
    format_hint = "check what the sender sends and its format (--format h264, h265 or mpegts)"

    def __init__(
        self, url: str, stream_format: StreamFormat = "auto", policy: Policy = "latest",
        timeout_s: float = 10.0, reconnect: int = 0,
        status: Callable[[str], None] = lambda message: None,
        selection: FrameSelection | None = None,
    ) -> None:
        super().__init__(url, policy, timeout_s, reconnect, status, selection)
        if stream_format not in FORMATS:
            raise UsageError(f"unknown --format {stream_format!r}",
                             "use auto, h264, h265 or mpegts")
        self.address = parse_udp_url(url)
        self.stream_format = stream_format
        check_port_free(self.address)

    def open_stream(self, timeout_s: float) -> tuple[InputContainer | None, int]:
        return _open_counting_bytes(
            self.address.ffmpeg_url(),
            _DEMUXERS.get(self.stream_format),
            timeout_s,
        )

    def open_failed(self, error: OSError) -> Exception:
        return InputError(f"cannot listen on {self.name}: {error.strerror}")


def _open_counting_bytes(
    url: str, stream_format: str | None, timeout_s: float,
) -> tuple[InputContainer | None, int]:
    """`av.open` the stream; (container, 0) once it is recognised, or (None, bytes that
    arrived) when the timeout passed first. FFmpeg reports how much it read only in a log
    line when it closes its input, so the open runs with FFmpeg's log captured (from every
    thread: FFmpeg's own UDP thread logs too, and nothing captured may reach stderr)."""
    import av
    import av.logging

    previous = av.logging.get_level()
    av.logging.set_level(av.logging.VERBOSE)
    try:
        with av.logging.Capture(False) as logs:
            try:
                container = av.open(url, format=stream_format, options=dict(DEMUXER_OPTIONS),
                                    timeout=(timeout_s, timeout_s))
            except av.error.ExitError:
                container = None
    finally:
        av.logging.set_level(previous)
    if container is not None:
        return container, 0
    arrived = [int(m[1]) for _, _, text in logs if (m := _BYTES_READ.search(text))]
    return None, sum(arrived)
