"""RTP payloads of H.264 (RFC 6184) and H.265 (RFC 7798) back into Annex B access units.

H.264: single NAL units (types 1-23), STAP-A (24) and FU-A (28): what GStreamer's
`rtph264pay`, FFmpeg's RTP muxer and drones' encoders send (packetization-mode 1).
H.265: single NAL units, aggregation packets (48) and fragmentation units (49), without
DONL fields (sprop-max-don-diff 0, as every live sender uses). An access unit ends at the
marker bit, or when the RTP timestamp changes (the marker packet was lost). A unit that
lost a packet is marked damaged, so the frame decoded from it is counted, not shown (and
so are the frames after it up to the next keyframe: they predict from the damaged one).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from aerovis.sources.nal import START_CODE, CodecSniffer, h264_type, h265_type, is_keyframe


@dataclass(frozen=True, slots=True)
class AccessUnit:
    """One frame's NAL units in Annex B form, with its RTP timestamp."""

    data: bytes
    timestamp: int
    damaged: bool
    #: It holds an IDR (or H.265 IRAP) picture: decoding starts afresh from it.
    keyframe: bool


@dataclass
class Depacketizer:
    """Collects one access unit at a time from in-order RTP payloads."""

    codec: str
    #: Payloads of a kind this receiver does not read (STAP-B, MTAP, FU-B, PACI).
    unsupported: int = 0
    _nals: list[bytes] = field(default_factory=list)
    _fragment: bytearray | None = None
    _timestamp: int | None = None
    _damaged: bool = False

    def push(self, payload: bytes, timestamp: int, marker: bool,
             lost_before: bool) -> list[AccessUnit]:
        """Add one packet's payload; the access units it completes."""
        done: list[AccessUnit] = []
        if self._timestamp is not None and timestamp != self._timestamp:
            # The previous frame's marker packet went missing; the packets lost may have
            # been its end (or this frame's start: both count as damaged).
            self._damaged = self._damaged or lost_before
            done += self._finish()
        self._timestamp = timestamp
        if lost_before:
            self._damaged = True
            self._fragment = None  # a fragment cut by the loss cannot be completed
        if self.codec == "h264":
            self._h264(payload)
        else:
            self._h265(payload)
        if marker:
            done += self._finish()
        return done

    def _finish(self) -> list[AccessUnit]:
        if self._fragment is not None:  # the fragment's end never came
            self._damaged, self._fragment = True, None
        nals, self._nals = self._nals, []
        damaged, self._damaged = self._damaged, False
        timestamp, self._timestamp = self._timestamp, None
        if timestamp is None or not (nals or damaged):
            return []  # an empty unit that is damaged says a frame was lost whole
        keyframe = any(is_keyframe(self.codec, nal) for nal in nals)
        return [AccessUnit(b"".join(START_CODE + nal for nal in nals), timestamp, damaged,
                           keyframe)]

    def _add(self, nal: bytes) -> None:
        if nal:
            self._nals.append(nal)

    def _aggregate(self, body: bytes) -> None:
        """NAL units each preceded by a 16-bit size (STAP-A, AP)."""
        offset = 0
        while offset + 2 <= len(body):
            size = struct.unpack_from("!H", body, offset)[0]
            offset += 2
            if size == 0 or offset + size > len(body):
                self._damaged = True
                return
            self._add(body[offset:offset + size])
            offset += size

    def _fragments(self, header: bytes, body: bytes, start: bool, end: bool) -> None:
        if start:
            self._fragment = bytearray(header + body)
        elif self._fragment is None:
            self._damaged = True  # its start was lost
            return
        else:
            self._fragment += body
        if end:
            self._add(bytes(self._fragment))
            self._fragment = None

    def _h264(self, payload: bytes) -> None:
        kind = h264_type(payload[0])
        if 1 <= kind <= 23:
            self._add(payload)
        elif kind == 24 and len(payload) > 1:  # STAP-A
            self._aggregate(payload[1:])
        elif kind == 28 and len(payload) > 2:  # FU-A
            fu = payload[1]
            header = bytes([(payload[0] & 0xE0) | (fu & 0x1F)])
            self._fragments(header, payload[2:], bool(fu & 0x80), bool(fu & 0x40))
        else:
            self.unsupported += 1

    def _h265(self, payload: bytes) -> None:
        if len(payload) < 3:
            self.unsupported += 1
            return
        kind = h265_type(payload[0])
        if kind < 48:
            self._add(payload)
        elif kind == 48:  # aggregation packet
            self._aggregate(payload[2:])
        elif kind == 49:  # fragmentation unit
            fu = payload[2]
            header = bytes([(payload[0] & 0x81) | ((fu & 0x3F) << 1), payload[1]])
            self._fragments(header, payload[3:], bool(fu & 0x80), bool(fu & 0x40))
        else:
            self.unsupported += 1


def sniff_rtp_payload(sniffer: CodecSniffer, payload: bytes) -> None:
    """Let `sniffer` see the parameter sets a payload carries read as either codec: alone,
    or first in an aggregation packet (where senders put them)."""
    if len(payload) < 2:
        return
    sniffer.see(payload)
    if h264_type(payload[0]) == 24 and len(payload) > 4:  # H.264 STAP-A
        sniffer.see(payload[3:])
    if h265_type(payload[0]) == 48 and len(payload) > 5:  # H.265 AP
        sniffer.see(payload[4:])
