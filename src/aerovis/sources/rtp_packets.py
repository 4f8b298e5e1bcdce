"""RTP packets (RFC 3550) in order: the fixed header, and a reorder buffer that puts
datagrams back in sequence, waits a short while for a missing one and counts what was lost.

Own code rather than FFmpeg's RTP demuxer so that a wrong payload type, datagrams that are
not RTP, reordering and loss can each be named and counted (FFmpeg drops such packets
silently or only logs them), and so that a frame is complete at its marker bit instead of
when the next one starts (FFmpeg's H.264 parser waits for that: one frame of latency).
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass, field

#: How long a gap in the sequence is waited for before its packets count as lost. Wi-Fi
#: reorders within a few milliseconds; a longer wait only adds latency after a real loss.
REORDER_WAIT_S = 0.03
#: Packets held at most while waiting for a gap to fill.
REORDER_MAX_PACKETS = 256
#: A jump in sequence numbers larger than this (either way) is a sender that restarted
#: with the same SSRC, not loss: the buffer starts over from it.
RESTART_JUMP = 3000
_HEADER = struct.Struct("!BBHII")


@dataclass(frozen=True, slots=True)
class RtpPacket:
    """The fields of one RTP packet the receiver uses."""

    payload_type: int
    marker: bool
    sequence: int
    timestamp: int
    ssrc: int
    payload: bytes


class NotRtp(ValueError):
    """A datagram that is not an RTP packet."""


def parse_rtp(datagram: bytes) -> RtpPacket:
    """The RTP packet in `datagram`: version 2, CSRCs, header extension and padding removed.
    Raises NotRtp for anything else (MPEG-TS, RTCP, garbage)."""
    if len(datagram) < _HEADER.size:
        raise NotRtp("shorter than an RTP header")
    first, second, sequence, timestamp, ssrc = _HEADER.unpack_from(datagram)
    if first >> 6 != 2:
        raise NotRtp("not RTP version 2")
    if 200 <= second <= 204:  # RTCP sender/receiver reports on the same port
        raise NotRtp("an RTCP packet")
    offset = _HEADER.size + 4 * (first & 0x0F)
    if first & 0x10:  # header extension: 16-bit profile, 16-bit length in words
        if len(datagram) < offset + 4:
            raise NotRtp("truncated header extension")
        words = struct.unpack_from("!H", datagram, offset + 2)[0]
        offset += 4 + 4 * words
    end = len(datagram)
    if first & 0x20:  # padding: the last byte says how much
        end -= datagram[-1]
    if end <= offset:
        raise NotRtp("no payload")
    return RtpPacket(second & 0x7F, bool(second & 0x80), sequence, timestamp, ssrc,
                     datagram[offset:end])


@dataclass
class SequenceCounters:
    """What the reorder buffer saw, for the run's summary."""

    received: int = 0
    lost: int = 0
    reordered: int = 0
    late: int = 0
    duplicates: int = 0
    restarts: int = 0


@dataclass
class ReorderBuffer:
    """Hands packets on in sequence order. A packet ahead of the next expected one waits
    until the gap fills or `wait_s` passes (or the buffer fills); the missing ones then
    count as lost and `gap_before` is set on the next packet handed on."""

    wait_s: float = REORDER_WAIT_S
    max_packets: int = REORDER_MAX_PACKETS
    counters: SequenceCounters = field(default_factory=SequenceCounters)
    _expected: int | None = None
    _held: dict[int, RtpPacket] = field(default_factory=dict)
    _gap_since: float | None = None
    _ssrc: int | None = None
    _lost_pending: bool = False

    def push(self, packet: RtpPacket, now: float | None = None) -> list[tuple[RtpPacket, bool]]:
        """Add a packet; the packets now ready, each with whether packets before it were
        lost."""
        now = time.monotonic() if now is None else now
        if packet.ssrc != self._ssrc:  # a new sender (or one that restarted): start over
            self._ssrc, self._expected, self._held, self._gap_since = packet.ssrc, None, {}, None
        self.counters.received += 1
        if self._expected is not None:
            ahead = (packet.sequence - self._expected) & 0xFFFF
            if RESTART_JUMP < ahead < 0x10000 - RESTART_JUMP:
                self.counters.restarts += 1
                self._expected, self._held, self._gap_since = None, {}, None
        if self._expected is None:
            self._expected = packet.sequence
        ahead = (packet.sequence - self._expected) & 0xFFFF
        if ahead >= 0x8000:  # behind the next expected: counted lost already
            self.counters.late += 1
            return []
        if packet.sequence in self._held:
            self.counters.duplicates += 1
            return []
        if ahead and not self._held:
            self._gap_since = now
        elif ahead == 0 and self._held:
            self.counters.reordered += 1
        self._held[packet.sequence] = packet
        ready = self._release()
        if self._held and len(self._held) >= self.max_packets:
            ready += self._give_up_gap()
        return ready + self.expire(now)

    def expire(self, now: float | None = None) -> list[tuple[RtpPacket, bool]]:
        """Packets that waited too long for a gap: the gap is lost, they go on."""
        now = time.monotonic() if now is None else now
        ready: list[tuple[RtpPacket, bool]] = []
        while self._held and self._gap_since is not None and now - self._gap_since >= self.wait_s:
            ready += self._give_up_gap()
            self._gap_since = now if self._held else None
        return ready

    def waiting(self) -> bool:
        """Whether packets are held behind a gap (the receiver should wake up to expire
        them)."""
        return bool(self._held)

    def _release(self) -> list[tuple[RtpPacket, bool]]:
        ready: list[tuple[RtpPacket, bool]] = []
        while self._expected in self._held:
            packet = self._held.pop(self._expected)
            ready.append((packet, self._lost_pending))
            self._lost_pending = False
            self._expected = (self._expected + 1) & 0xFFFF
        if not self._held:
            self._gap_since = None
        return ready

    def _give_up_gap(self) -> list[tuple[RtpPacket, bool]]:
        assert self._expected is not None
        nearest = min(self._held, key=lambda seq: (seq - self._expected) & 0xFFFF)
        self.counters.lost += (nearest - self._expected) & 0xFFFF
        self._expected = nearest
        self._lost_pending = True
        return self._release()
