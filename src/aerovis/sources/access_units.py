"""A demuxer written in Python, shown to the live reader as a PyAV container.

RTP and PaVE receivers find each frame's access unit themselves (from marker bits or frame
headers); this wraps a stream of such units and one PyAV decoder in the three things
`sources.live` asks of a container (`streams.video`, `demux`, `close`), so those protocols
share the reader thread, the policies and the counting of broken frames with UDP.
"""

from __future__ import annotations

import errno
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from aerovis.sources.nal import FFMPEG_NAME


@dataclass(frozen=True, slots=True)
class Unit:
    """One frame's coded bytes, its time in `time_base` units, and whether part of it was
    lost on the way (no bytes: all of it)."""

    data: bytes
    pts: int | None
    damaged: bool = False


class _UnitPacket:
    """What the reader needs of a packet: `decode()` and `is_corrupt`."""

    __slots__ = ("_decoder", "_packet", "is_corrupt")

    def __init__(self, decoder: Any, packet: Any, damaged: bool) -> None:
        self._decoder = decoder
        self._packet = packet
        self.is_corrupt = damaged

    def decode(self) -> list[Any]:
        if self._packet is None:  # a frame lost whole: counted like one that fails
            import av

            raise av.error.InvalidDataError(errno.EINVAL, "frame lost in transit")
        return self._decoder.decode(self._packet)


class _VideoStream:
    """The one video stream: its decoder, with the settings the reader makes."""

    def __init__(self, codec: str, extradata: bytes | None) -> None:
        import av

        self.codec_context = av.CodecContext.create(FFMPEG_NAME[codec], "r")
        if extradata:
            self.codec_context.extradata = extradata

    @property
    def thread_type(self) -> Any:
        return self.codec_context.thread_type

    @thread_type.setter
    def thread_type(self, value: Any) -> None:
        self.codec_context.thread_type = value

    @property
    def thread_count(self) -> int:
        return self.codec_context.thread_count

    @thread_count.setter
    def thread_count(self, value: int) -> None:
        self.codec_context.thread_count = value


class _Streams:
    def __init__(self, video: _VideoStream) -> None:
        self.video = [video]


class UnitContainer:
    """Access units from `units` decoded with FFmpeg's `codec` decoder; `close` runs
    `on_close` (the receiver's socket)."""

    def __init__(self, codec: str, units: Iterator[Unit], time_base: Fraction,
                 on_close: Callable[[], None] = lambda: None,
                 extradata: bytes | None = None) -> None:
        self._units = units
        self._time_base = time_base
        self._on_close = on_close
        self.streams = _Streams(_VideoStream(codec, extradata))

    def demux(self, stream: _VideoStream | None = None) -> Iterator[_UnitPacket]:
        import av

        decoder = self.streams.video[0].codec_context
        for unit in self._units:
            if not unit.data:
                yield _UnitPacket(decoder, None, True)
                continue
            packet = av.Packet(unit.data)
            if unit.pts is not None:
                packet.pts = unit.pts
                packet.time_base = self._time_base
            yield _UnitPacket(decoder, packet, unit.damaged)

    def close(self) -> None:
        self._on_close()
