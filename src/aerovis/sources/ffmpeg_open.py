"""Open a network input with FFmpeg's log captured, for protocols whose refusals and
checks FFmpeg reports only in its log (an RTSP server's status line, the stream name an
RTMP publisher asked for). Nothing captured reaches stderr: FFmpeg's lines can carry the
URL, credentials included."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from av.container import InputContainer


@dataclass
class OpenAttempt:
    """What one `av.open` gave: a container, or the error it raised, or a timeout."""

    container: InputContainer | None = None
    error: Exception | None = None
    timed_out: bool = False
    #: FFmpeg's log lines while opening, as (level, component, text).
    logs: list[tuple[int, str, str]] = field(default_factory=list)

    def log_texts(self) -> list[str]:
        return [text.strip() for _, _, text in self.logs]


def open_logged(url: str, stream_format: str | None, options: dict[str, str],
                timeout_s: float) -> OpenAttempt:
    """`av.open(url)` with FFmpeg's log (from every thread) captured; never raises an
    FFmpeg error: it is returned in the attempt."""
    import av
    import av.logging

    attempt = OpenAttempt()
    previous = av.logging.get_level()
    av.logging.set_level(av.logging.VERBOSE)
    try:
        with av.logging.Capture(False) as logs:
            try:
                attempt.container = av.open(url, format=stream_format, options=dict(options),
                                            timeout=(timeout_s, timeout_s))
            except av.error.ExitError:
                attempt.timed_out = True
            except av.error.FFmpegError as error:
                attempt.error = error
    finally:
        av.logging.set_level(previous)
    attempt.logs = list(logs)
    return attempt
