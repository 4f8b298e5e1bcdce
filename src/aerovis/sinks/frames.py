"""Sinks that need the picture as well as the record (annotated video, images, streams).

The detect loop hands every record to every sink through `deliver`: a sink with a
`write_frame(frame, record)` method gets the frame too, any other gets `write(record)`.
New sinks of either kind plug in here without touching the loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

from aerovis.frame import Frame


@runtime_checkable
class FrameSink(Protocol):
    """A sink that draws or stores the frame's image with its record."""

    def write_frame(self, frame: Frame, record: dict[str, Any]) -> None: ...

    def close(self) -> None: ...


def frame_sink_flags(sinks: Sequence[Any]) -> list[bool]:
    """Which of the sinks take the frame too (checking a protocol costs microseconds: the
    detect loop asks once per run, not per frame)."""
    return [isinstance(sink, FrameSink) for sink in sinks]


def deliver(sinks: Sequence[Any], frame: Frame, record: dict[str, Any],
            flags: Sequence[bool] | None = None) -> None:
    """Give one processed frame's record (and, to frame sinks, the frame) to every sink;
    `flags` are `frame_sink_flags(sinks)`, when already known."""
    for sink, takes_frame in zip(sinks, flags or frame_sink_flags(sinks), strict=True):
        if takes_frame:
            sink.write_frame(frame, record)
        else:
            sink.write(record)
