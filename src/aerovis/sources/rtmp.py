"""Live video pushed over RTMP: aerovis is the server a DJI app's "custom RTMP" live
stream (or OBS, or `ffmpeg -f flv`) publishes to, one publisher at a time.

FFmpeg's RTMP protocol in listen mode accepts a connection, answers the handshake and
the publisher's `connect` and `publish` commands, and hands the FLV stream to the
demuxer. It accepts any application and stream name, though: it only logs a warning when
they differ from its URL ("App field don't match up: A <-> B", "Unexpected stream K,
expecting KEY"). So the open runs with FFmpeg's log captured, and a publisher whose
application differs, or whose stream key differs when the URL gives one, has its
connection closed before a frame is decoded: it has already been told `Publish.Start`
(FFmpeg answers before aerovis can look), so it sees its connection drop rather than a
refusal. That publisher is an attempt `--reconnect` repeats (aerovis listens again); when
none is left the run ends with exit 4. The key is a password of sorts: the source's name
shows it as `***` and no message repeats the key a publisher sent.
"""

from __future__ import annotations

import errno
import ipaddress
import re
import socket
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from aerovis.errors import InputError, UsageError
from aerovis.sources.base import FrameSelection
from aerovis.sources.ffmpeg_open import open_logged
from aerovis.sources.live import LiveSource, Policy, StreamUnavailable

if TYPE_CHECKING:
    from av.container import InputContainer

DEFAULT_PORT = 1935
MASK = "***"
#: The FLV demuxer's options: low delay and a short probe, as for the other live inputs.
DEMUXER_OPTIONS: dict[str, str] = {"listen": "1", "flags": "low_delay", "probesize": "32768",
                                   "analyzeduration": "100000"}
_URL = re.compile(r"rtmp://(?P<host>@|\[[0-9A-Fa-f:.]+\]|[^:/?#@\[\]]*)(?::(?P<port>\d{1,5}))?"
                  r"/(?P<app>[A-Za-z0-9._~-]+)(?:/(?P<key>[A-Za-z0-9._~=+-]+))?/?")
#: Errors of FFmpeg's bind: the port was taken since the check, or is not ours to take.
_CANNOT_LISTEN = (errno.EADDRINUSE, errno.EACCES, errno.EADDRNOTAVAIL)
_APP_MISMATCH = re.compile(r"App field don't match up: (?P<sent>.*) <-> ")
_KEY_MISMATCH = re.compile(r"Unexpected stream .*, expecting ")


@dataclass(frozen=True)
class RtmpListen:
    """Where to listen (an empty host: every interface) and what a publisher must name."""

    host: str
    port: int
    app: str
    key: str | None

    def ffmpeg_url(self) -> str:
        host = self.host or "0.0.0.0"
        if ":" in host:
            host = f"[{host}]"
        return f"rtmp://{host}:{self.port}/{self.app}" + (f"/{self.key}" if self.key else "")

    def shown(self) -> str:
        host = "@" if not self.host else (f"[{self.host}]" if ":" in self.host else self.host)
        return f"rtmp://{host}:{self.port}/{self.app}" + (f"/{MASK}" if self.key else "")


def parse_rtmp_url(text: str) -> RtmpListen:
    """`rtmp://@:PORT/APP/KEY` (every interface), `rtmp://ADDRESS:PORT/APP/KEY`, without
    `/KEY` to accept any key; the port defaults to 1935. A bad URL is a usage error."""
    match = _URL.fullmatch(text)
    usage = ("aerovis listens for the publisher: write rtmp://@:1935/APP/KEY (every interface) "
             "or rtmp://LOCAL-ADDRESS:1935/APP/KEY, and publish to rtmp://THIS-MACHINE:1935/APP/KEY")
    if not match:
        shown = re.sub(r"^(rtmp://[^/]*/[^/]*/).+$", rf"\g<1>{MASK}", text)
        raise UsageError(f"malformed RTMP URL {shown!r}", usage)
    key = match["key"]
    shown = text.replace(key, MASK) if key else text
    port = int(match["port"] or DEFAULT_PORT)
    if not 1 <= port <= 65535:
        raise UsageError(f"port {port} in {shown!r} is outside 1..65535", usage)
    host = match["host"].strip("[]")
    host = "" if host in ("@", "") else host
    if host:
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise UsageError(f"listen address {host!r} in {shown!r} is not an IP address of "
                             "this machine", usage) from None
    return RtmpListen(host=host, port=port, app=match["app"], key=key)


def check_port_free(listen: RtmpListen) -> None:
    """Refuse a TCP port another program listens on (exit 3), before FFmpeg tries it."""
    family = socket.AF_INET6 if ":" in listen.host else socket.AF_INET
    probe = socket.socket(family, socket.SOCK_STREAM)
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as FFmpeg binds it
    try:
        probe.bind((listen.host or "0.0.0.0", listen.port))
    except OSError as exc:
        hint = ("ports below 1024 need root: use 1935" if exc.errno == errno.EACCES else
                "stop the program using it or pick another port")
        raise InputError(f"cannot listen on TCP port {listen.port}: {exc.strerror}",
                         hint) from None
    finally:
        probe.close()


class RtmpSource(LiveSource):
    """A live stream a publisher pushes to aerovis over RTMP (FLV: H.264 video)."""

    scheme = "rtmp"
    listens = True
    format_hint = "check that the publisher sends H.264 video"
    silence_hint = ("no publisher connected: check the RTMP URL in the drone's app (this "
                    "machine's address, the port, APP/KEY); --timeout S waits longer")

    def __init__(
        self, url: str, policy: Policy = "latest", timeout_s: float = 10.0, reconnect: int = 0,
        status: Callable[[str], None] = lambda message: None,
        selection: FrameSelection | None = None,
    ) -> None:
        super().__init__(url, policy, timeout_s, reconnect, status, selection)
        self.listen = parse_rtmp_url(url)
        self.name = self.listen.shown()
        check_port_free(self.listen)

    def frame_time(self, picture_time: float | None, since_start_s: float) -> float | None:
        return picture_time  # FLV stamps every packet; never mix in the wall clock

    def open_stream(self, timeout_s: float) -> tuple[InputContainer | None, int]:
        attempt = open_logged(self.listen.ffmpeg_url(), "flv", DEMUXER_OPTIONS, timeout_s)
        if attempt.timed_out:
            return None, 0
        if attempt.container is None:
            error = attempt.error
            if isinstance(error, OSError) and error.errno in _CANNOT_LISTEN:
                raise InputError(f"cannot listen on {self.name}: {error.strerror}",
                                 "stop the program using the port or pick another")
            raise StreamUnavailable(
                "a publisher connected but its stream could not be read "
                f"({getattr(error, 'strerror', None) or type(error).__name__})",
                "check that the publisher sends RTMP (FLV) with H.264 video")
        refusal = self._refusal(attempt.log_texts())
        if refusal is not None:
            attempt.container.close()  # the publisher's connection drops here
            raise refusal
        return attempt.container, 0

    def _refusal(self, log_lines: list[str]) -> StreamUnavailable | None:
        """Why the publisher that connected is refused, from FFmpeg's warnings, if it is."""
        for line in log_lines:
            if app := _APP_MISMATCH.search(line):
                return StreamUnavailable(
                    f"a publisher asked for application {app['sent'].split('/')[0]!r}, not "
                    f"{self.listen.app!r}, and was refused",
                    f"publish to rtmp://THIS-MACHINE:{self.listen.port}/{self.listen.app}/KEY")
        if self.listen.key and any(_KEY_MISMATCH.search(line) for line in log_lines):
            return StreamUnavailable(
                "a publisher sent the wrong stream key and was refused",
                "set the same key in the publisher's RTMP URL as in aerovis's")
        return None
