"""Live video from an RTSP server: what Parrot ANAFI, Skydio and most IP cameras serve.

aerovis is the client: FFmpeg's RTSP demuxer asks the server for the stream (DESCRIBE,
SETUP, PLAY) and receives its RTP packets interleaved on the RTSP connection
(`--rtsp-transport tcp`, the default: one TCP connection passes Wi-Fi links, NAT and
firewalls) or on UDP ports of their own (`--rtsp-transport udp`: no retransmission delay,
but lost packets stay lost and a firewall may block them). The reader thread, hand-over
policies and reconnects are `sources.live`'s.

A password in the URL (`rtsp://user:password@host/path`) goes to FFmpeg only: the source's
name, and so every record, status line and error, shows it as `***`.

Refusals: FFmpeg raises an HTTP-style error and logs the server's status line ("method
DESCRIBE failed: 404 (Not Found)"); the line is captured and its status and reason are
reported, and the run ends at once (exit 4): retrying would get the same answer. A server
that cannot be reached (connection refused, no route) may be a camera still booting, so
that is an attempt `--reconnect` repeats.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal
from urllib.parse import SplitResult, urlsplit

from aerovis.errors import StreamError, UsageError
from aerovis.sources.base import FrameSelection
from aerovis.sources.ffmpeg_open import OpenAttempt, open_logged
from aerovis.sources.live import LiveSource, Policy, StreamUnavailable

if TYPE_CHECKING:
    from av.container import InputContainer

RtspTransport = Literal["tcp", "udp"]
TRANSPORTS: tuple[str, ...] = ("tcp", "udp")
DEFAULT_PORT = 554
#: Low delay, and a short probe: the server's SDP already names the codec and its parameters.
DEMUXER_OPTIONS: dict[str, str] = {"flags": "low_delay", "probesize": "32768",
                                   "analyzeduration": "100000"}
MASK = "***"
_STATUS_LINE = re.compile(
    r"method (?P<method>[A-Z_]+) failed: (?P<code>\d{3})\s*\(?(?P<reason>[^)]*?)\)?\s*$")
_USERINFO = re.compile(r"(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*://)(?P<user>[^:@/\s]*):[^@/\s]*@")
_SECRET_QUERY = re.compile(r"(?i)(?P<key>[?&][^=&#]*(?:pass|pwd|token|secret|auth|key)[^=&#]*=)"
                           r"[^&#]*")


def mask_credentials(url: str) -> str:
    """`url` with its password, and query values that look like secrets, shown as ***;
    also for a malformed URL, which is printed in its error."""
    masked = _USERINFO.sub(lambda m: f"{m['scheme']}{m['user']}:{MASK}@", url)
    return _SECRET_QUERY.sub(lambda m: f"{m['key']}{MASK}", masked)


@dataclass(frozen=True)
class RtspUrl:
    """A parsed `rtsp://[user[:password]@]host[:port][/path]`."""

    url: str
    host: str
    port: int
    path: str
    has_login: bool
    password: str | None

    @property
    def shown(self) -> str:
        return mask_credentials(self.url)


def parse_rtsp_url(text: str) -> RtspUrl:
    """Check an `rtsp://` URL before anything connects; a bad one is a usage error whose
    message shows the URL with its password masked."""
    shown = mask_credentials(text)
    usage = "write rtsp://HOST[:PORT]/PATH, with USER:PASSWORD@ before HOST if the camera asks"
    if any(c.isspace() for c in text):
        raise UsageError(f"malformed RTSP URL {shown!r}: it contains a space", usage)
    try:
        parts: SplitResult = urlsplit(text)
        port = parts.port
    except ValueError:
        raise UsageError(f"malformed RTSP URL {shown!r}: the port is not a number in "
                         "1..65535", usage) from None
    if parts.scheme != "rtsp" or not parts.hostname:
        raise UsageError(f"malformed RTSP URL {shown!r}: it names no host", usage)
    if port == 0:
        raise UsageError(f"malformed RTSP URL {shown!r}: port 0", usage)
    return RtspUrl(url=text, host=parts.hostname, port=port or DEFAULT_PORT,
                   path=parts.path or "/", has_login=parts.username is not None,
                   password=parts.password or None)


class RtspSource(LiveSource):
    """A live stream read from an RTSP server over TCP (interleaved) or UDP."""

    scheme = "rtsp"
    format_hint = "check that the server's stream is H.264 or H.265 video"

    def __init__(
        self, url: str, transport: RtspTransport = "tcp", policy: Policy = "latest",
        timeout_s: float = 10.0, reconnect: int = 0,
        status: Callable[[str], None] = lambda message: None,
        selection: FrameSelection | None = None,
    ) -> None:
        super().__init__(url, policy, timeout_s, reconnect, status, selection)
        if transport not in TRANSPORTS:
            raise UsageError(f"unknown --rtsp-transport {transport!r}", "use tcp or udp")
        self.address = parse_rtsp_url(url)
        self.transport = transport
        self.name = self.address.shown
        if transport == "udp":
            self.silence_hint = ("RTP over UDP may be blocked on the way (a firewall, NAT): "
                                 "try --rtsp-transport tcp; --timeout S waits longer")
        else:
            self.silence_hint = ("check that the camera is streaming; --reconnect N retries, "
                                 "--timeout S waits longer")

    def frame_time(self, picture_time: float | None, since_start_s: float) -> float | None:
        return picture_time  # RTP carries time; FFmpeg gives the very first packet none

    def open_stream(self, timeout_s: float) -> tuple[InputContainer | None, int]:
        options = {**DEMUXER_OPTIONS, "rtsp_transport": self.transport}
        started = time.monotonic()
        attempt = open_logged(self.address.url, "rtsp", options, timeout_s)
        if attempt.container is not None:
            return attempt.container, 0
        if attempt.timed_out:
            return None, 0
        raise self._refusal(attempt, waited_out=time.monotonic() - started >= timeout_s)

    def _refusal(self, attempt: OpenAttempt, waited_out: bool) -> Exception:
        """The error for an open that failed: final for a server's refusal, an attempt to
        repeat for a server that cannot be reached."""
        import av

        error = attempt.error
        where = f"{self.address.host}:{self.address.port}"
        status = next((m for line in attempt.log_texts()
                       if (m := _STATUS_LINE.search(line))), None)
        told = f"{status['code']} {status['reason']}".strip() if status else None
        if isinstance(error, av.error.HTTPUnauthorizedError) or (status and
                                                                  status["code"] == "401"):
            if self.address.has_login:
                return StreamError(f"{self.name}: the server refused the user name and "
                                   f"password ({told or '401 Unauthorized'})",
                                   "check the credentials in the URL")
            return StreamError(f"{self.name}: the server asks for a login "
                               f"({told or '401 Unauthorized'})",
                               "put them in the URL: rtsp://USER:PASSWORD@HOST/PATH")
        if isinstance(error, av.error.HTTPNotFoundError) or (status and status["code"] == "404"):
            return StreamError(f"{self.name}: the server has no stream at "
                               f"{self.address.path} ({told or '404 Not Found'})",
                               "check the path: the camera's manual or app names it")
        if status:
            return StreamError(f"{self.name}: the server refused {status['method']} ({told})",
                               "check the URL and the camera's stream settings")
        if isinstance(error, ConnectionRefusedError):
            return StreamUnavailable(
                f"connection refused at {where}: no RTSP server listens there",
                f"check the address and port (RTSP's default is {DEFAULT_PORT}) and that the "
                "camera is on; --reconnect N keeps trying")
        if waited_out:  # FFmpeg's read of the server's reply was cut by the timeout
            return StreamUnavailable(
                f"the server at {where} accepted the connection but did not answer in "
                f"{self.timeout_s:g} s", "check the port and that the camera's RTSP server "
                "runs; --timeout S waits longer, --reconnect N keeps trying")
        if isinstance(error, av.error.InvalidDataError):
            return StreamError(f"{self.name}: the server at {where} does not answer as an "
                               "RTSP server", "check the port and the scheme of the URL")
        reason = getattr(error, "strerror", None) or type(error).__name__
        detail = _last_error_line(attempt, self.address.password)
        return StreamUnavailable(
            f"cannot reach {where}: {reason}" + (f" ({detail})" if detail else ""),
            "check the address, the network and that the camera is on; --reconnect N keeps "
            "trying")


def _last_error_line(attempt: OpenAttempt, password: str | None) -> str | None:
    """FFmpeg's last error line, masked (it may repeat the URL)."""
    import av.logging

    errors = [text.strip() for level, _, text in attempt.logs if level <= av.logging.ERROR]
    if not errors:
        return None
    line = mask_credentials(errors[-1])
    return line.replace(password, MASK) if password else line
