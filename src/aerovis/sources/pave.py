"""PaVE, the Parrot Video Encapsulation the AR.Drone 2.0 wraps each H.264 frame in on its
TCP video port 5555 (the SDK's `parrot_video_encapsulation_t`, little-endian).

Each frame is a header (signature "PaVE", version, codec, header size, payload size,
encoded and display sizes, frame number, timestamp in ms, frame type, control, ...) and then
`payload_size` bytes of H.264: one access unit. The header is 64 bytes on most firmware and
68 on some; `header_size` says which, so the parser skips what it does not read.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

SIGNATURE = b"PaVE"
#: The fields read: signature, version, codec, header size, payload size, encoded width and
#: height, display width and height, frame number, timestamp (ms), total chunks, chunk
#: index, frame type, control.
_FIELDS = struct.Struct("<4sBBHIHHHHIIBBBB")
MIN_HEADER_BYTES = 64
#: PaVE video_codec values (the SDK's parrot_video_encapsulation_codecs_t).
CODEC_NAMES = {0: "unknown", 1: "VLIB", 2: "P264", 3: "MPEG-4 part 2", 4: "H.264"}
CODEC_H264 = 4
#: control: the header announces a frame sent later and carries no payload.
CONTROL_ADVERTISEMENT = 0x01
#: frame_type: an IDR frame (with its SPS and PPS).
FRAME_TYPE_IDR = 1
_MAX_PAYLOAD_BYTES = 8 * 1024 * 1024


class NotPave(ValueError):
    """Bytes that are not a PaVE header."""


@dataclass(frozen=True, slots=True)
class PaveHeader:
    """The header fields aerovis uses."""

    version: int
    codec: int
    header_size: int
    payload_size: int
    width: int
    height: int
    frame_number: int
    timestamp_ms: int
    frame_type: int
    control: int

    @property
    def has_payload(self) -> bool:
        return not self.control & CONTROL_ADVERTISEMENT


def parse_header(data: bytes) -> PaveHeader:
    """The header at the start of `data` (at least MIN_HEADER_BYTES long)."""
    if len(data) < _FIELDS.size or data[:4] != SIGNATURE:
        raise NotPave("no PaVE signature")
    (_, version, codec, header_size, payload_size, width, height, _, _, frame_number,
     timestamp, _, _, frame_type, control) = _FIELDS.unpack_from(data)
    if header_size < MIN_HEADER_BYTES or payload_size > _MAX_PAYLOAD_BYTES:
        raise NotPave(f"implausible sizes (header {header_size}, payload {payload_size})")
    return PaveHeader(version, codec, header_size, payload_size, width, height, frame_number,
                      timestamp, frame_type, control)

