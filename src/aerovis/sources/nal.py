"""H.264 and H.265 NAL units: Annex B start codes, keyframes, and telling the two codecs
apart by their parameter sets (so that `--codec h265` on an H.264 stream is named, not
reported as "no picture decodes")."""

from __future__ import annotations

import re
from typing import Literal

Codec = Literal["h264", "h265"]
CODECS: tuple[str, ...] = ("h264", "h265")
#: FFmpeg's decoder and raw-stream demuxer for each codec.
FFMPEG_NAME: dict[str, str] = {"h264": "h264", "h265": "hevc"}
START_CODE = b"\x00\x00\x00\x01"
_START = re.compile(b"\x00\x00\x01")
#: profile_idc values an H.264 SPS starts with (the byte after its NAL header).
_H264_PROFILES = frozenset((44, 66, 77, 83, 86, 88, 100, 110, 118, 122, 128, 134, 135, 138,
                            139, 144, 244))


def h264_type(header: int) -> int:
    return header & 0x1F


def h265_type(header: int) -> int:
    return (header >> 1) & 0x3F


def is_keyframe(codec: str, nal: bytes) -> bool:
    """An IDR slice (H.264) or an IRAP picture's slice (H.265): decoding can start there."""
    if not nal:
        return False
    if codec == "h264":
        return h264_type(nal[0]) == 5
    return 16 <= h265_type(nal[0]) <= 21


def nal_units(annex_b: bytes) -> list[bytes]:
    """The NAL units of an Annex B byte string (start codes removed)."""
    starts = [m.end() for m in _START.finditer(annex_b)]
    units = []
    for i, begin in enumerate(starts):
        end = starts[i + 1] - 3 if i + 1 < len(starts) else len(annex_b)
        units.append(annex_b[begin:end].rstrip(b"\x00"))
    return [u for u in units if u]


class CodecSniffer:
    """Counts the parameter sets of either codec among the NAL units seen, to say which
    codec a stream that does not decode really carries."""

    def __init__(self) -> None:
        self.h264 = 0
        self.h265 = 0

    def see(self, nal: bytes) -> None:
        if len(nal) < 2 or nal[0] & 0x80:
            return
        if h264_type(nal[0]) == 7 and nal[1] in _H264_PROFILES:
            self.h264 += 1
        elif h265_type(nal[0]) in (32, 33, 34) and nal[1] == 0x01:
            self.h265 += 1

    def see_annex_b(self, data: bytes) -> None:
        for nal in nal_units(data):
            self.see(nal)

    def looks_like(self) -> Codec | None:
        if self.h264 > self.h265:
            return "h264"
        if self.h265 > self.h264:
            return "h265"
        return None


def codec_hint(sniffer: CodecSniffer, codec: str, fallback: str) -> str:
    """The remedy for a stream that gives no picture: the other codec, when its parameter
    sets were seen; else `fallback`."""
    seen = sniffer.looks_like()
    if seen is not None and seen != codec:
        return (f"its parameter sets are {seen.upper().replace('H', 'H.')}, not "
                f"{codec.upper().replace('H', 'H.')}: give --codec {seen}")
    return fallback
