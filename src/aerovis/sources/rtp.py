"""Live RTP over UDP: H.264 or H.265 as PX4 and ArduPilot companion computers send it to
QGroundControl on port 5600 (GStreamer's `rtph264pay`, payload type 96, no SDP sent).

The receiver is aerovis's own (see `rtp_packets`): datagrams are parsed, put back in
sequence, their loss counted, the payload reassembled into access units that end at the
marker bit and decoded by PyAV's decoder. Parameter sets come in-band (`config-interval=1`)
or from `--sdp FILE` (what `ffmpeg -f rtp -sdp_file` writes: FFmpeg sends them only there
when it copies a stream from an MP4).
"""

from __future__ import annotations

import socket
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

from aerovis.errors import InputError, StreamError, UsageError
from aerovis.sources.access_units import Unit, UnitContainer
from aerovis.sources.base import FrameSelection
from aerovis.sources.live import LiveSource, Policy
from aerovis.sources.nal import CODECS, START_CODE, CodecSniffer, codec_hint
from aerovis.sources.rtp_packets import (
    NotRtp,
    ReorderBuffer,
    RtpPacket,
    SequenceCounters,
    parse_rtp,
)
from aerovis.sources.rtp_payload import Depacketizer, sniff_rtp_payload
from aerovis.sources.sdp import SdpVideo, read_sdp
from aerovis.sources.udp import UdpAddress, check_port_free, parse_udp_url

if TYPE_CHECKING:
    from av.container import InputContainer

DEFAULT_PAYLOAD_TYPE = 96
_RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024
#: How often a quiet socket wakes up to see whether the run stops.
_POLL_S = 0.2


@dataclass(frozen=True)
class RtpSettings:
    """What the receiver expects: payload type, codec, clock rate, out-of-band parameter
    sets (from an SDP)."""

    payload_type: int = DEFAULT_PAYLOAD_TYPE
    codec: str = "h264"
    clock_rate: int = 90000
    parameter_sets: tuple[bytes, ...] = ()


def rtp_settings(payload_type: int | None, codec: str | None, sdp: Path | None,
                 port: int) -> RtpSettings:
    """The options and the SDP file combined; a contradiction between them is refused."""
    if codec is not None and codec not in CODECS:
        raise UsageError(f"unknown --codec {codec!r}", "use h264 or h265")
    if payload_type is not None and not 0 <= payload_type <= 127:
        raise UsageError(f"--rtp-payload-type {payload_type} is outside 0..127",
                         "dynamic payload types are 96..127; PX4 and QGroundControl use 96")
    if sdp is None:
        return RtpSettings(DEFAULT_PAYLOAD_TYPE if payload_type is None else payload_type,
                           codec or "h264")
    video: SdpVideo = read_sdp(sdp)
    for option, given, described in (("--rtp-payload-type", payload_type, video.payload_type),
                                     ("--codec", codec, video.codec)):
        if given is not None and given != described:
            raise UsageError(f"{option} {given} contradicts --sdp {sdp} ({described})",
                             f"drop {option}: the SDP says what the sender sends")
    if video.port not in (0, port):
        raise UsageError(f"--sdp {sdp} describes port {video.port}, the input listens on {port}",
                         f"listen on rtp://@:{video.port}, or give the SDP of this stream")
    return RtpSettings(video.payload_type, video.codec, video.clock_rate, video.parameter_sets)


@dataclass
class RtpCounters:
    """Totals over every connection of a run, for the summary."""

    sequence: SequenceCounters
    not_rtp: int = 0
    other_payload_types: int = 0
    unsupported: int = 0


class RtpSource(LiveSource):
    """RTP packets on a UDP port carrying H.264 or H.265."""

    scheme = "rtp"
    listens = True
    signals_end = False
    #: B-frames arrive in decoding order with their own timestamps: let the decoder put
    #: them back in order (a stream without B-frames comes out with no delay either way).
    low_delay_decoder = False

    def __init__(
        self, url: str, settings: RtpSettings | None = None, policy: Policy = "latest",
        timeout_s: float = 10.0, reconnect: int = 0,
        status: Callable[[str], None] = lambda message: None,
        selection: FrameSelection | None = None,
    ) -> None:
        super().__init__(url, policy, timeout_s, reconnect, status, selection)
        self.address: UdpAddress = parse_udp_url(url, scheme="rtp")
        self.settings = settings or RtpSettings()
        self.counters = RtpCounters(SequenceCounters())
        self.sniffer = CodecSniffer()
        #: When the first connection's first packet came: later ones continue its clock.
        self._first_heard: float | None = None
        check_port_free(self.address)

    @property
    def format_hint(self) -> str:  # type: ignore[override]
        return codec_hint(self.sniffer, self.settings.codec,
                          "check the sender's codec (--codec h264 or h265) and that it sends "
                          "its SPS/PPS in-band or give --sdp FILE")

    def open_failed(self, error: OSError) -> Exception:
        return InputError(f"cannot listen on {self.name}: {error.strerror}")

    def open_stream(self, timeout_s: float) -> tuple[InputContainer | None, int]:
        sock = socket.socket(socket.AF_INET6 if ":" in self.address.host else socket.AF_INET,
                             socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _RECEIVE_BUFFER_BYTES)
            sock.bind((self.address.host or "0.0.0.0", self.address.port))
            first = self._first_packet(sock, timeout_s)
        except BaseException:
            sock.close()
            raise
        if first is None:
            sock.close()
            return None, 0
        container = UnitContainer(
            self.settings.codec, self._units(sock, first, timeout_s),
            Fraction(1, self.settings.clock_rate), on_close=sock.close,
        )
        return container, 0  # type: ignore[return-value]

    def stream_report(self) -> list[str]:
        """Loss, reordering and packets ignored, when there were any."""
        seq, counts = self.counters.sequence, self.counters
        notes = []
        if seq.lost or seq.reordered or seq.late:
            notes.append(f"RTP: {seq.received} packets, {seq.lost} lost, {seq.reordered} "
                         f"reordered (put back in order), {seq.late} too late")
        ignored = {"not RTP": counts.not_rtp, "of another payload type":
                   counts.other_payload_types, "of a kind not read (STAP-B, MTAP, FU-B)":
                   counts.unsupported, "duplicated": seq.duplicates}
        notes += [f"RTP: ignored {n} packet(s) {what}" for what, n in ignored.items() if n]
        if seq.restarts:
            notes.append(f"RTP: the sender restarted its sequence {seq.restarts} time(s)")
        return notes

    # receiving ---------------------------------------------------------------------
    def _first_packet(self, sock: socket.socket, timeout_s: float) -> RtpPacket | None:
        """The first packet of the expected payload type, or None when nothing came in
        `timeout_s`; datagrams that are all of another kind are named."""
        deadline = time.monotonic() + timeout_s
        others: Counter[int] = Counter()
        not_rtp, looks_like_ts = 0, False
        while not self.should_stop():
            left = deadline - time.monotonic()
            if left <= 0:
                break
            sock.settimeout(min(left, _POLL_S))
            try:
                datagram = sock.recv(65536)
            except TimeoutError:
                continue
            try:
                packet = parse_rtp(datagram)
            except NotRtp:
                not_rtp += 1
                looks_like_ts = looks_like_ts or datagram[:1] == b"\x47"
                continue
            if packet.payload_type == self.settings.payload_type:
                self.counters.not_rtp += not_rtp  # the summary tells these; errors do not
                self.counters.other_payload_types += sum(others.values())
                return packet
            others[packet.payload_type] += 1
        if others:
            seen, _ = others.most_common(1)[0]
            raise StreamError(
                f"{self.name}: RTP packets arrive with payload type {seen}, not "
                f"{self.settings.payload_type}",
                f"give --rtp-payload-type {seen} (or the sender's SDP with --sdp FILE)",
            )
        if not_rtp:
            also = ("; they look like MPEG-TS: read them as udp://" if looks_like_ts
                    else ": check what the sender sends")
            raise StreamError(f"{self.name}: {not_rtp} datagrams arrived in {timeout_s:g} s "
                              f"but none is an RTP packet", also.lstrip("; :"))
        return None

    def _units(self, sock: socket.socket, first: RtpPacket, timeout_s: float) -> Iterator[Unit]:
        """Access units until the stream is quiet for `timeout_s`."""
        reorder = ReorderBuffer(counters=self.counters.sequence)
        depacketizer = Depacketizer(self.settings.codec)
        now = time.monotonic()
        if self._first_heard is None:
            self._first_heard = now
        # `t` goes on after a reconnect: a new stream starts where the wall clock is
        clock = _ExtendedClock(round((now - self._first_heard) * self.settings.clock_rate))
        prefix = b"".join(START_CODE + unit for unit in self.settings.parameter_sets)
        last_heard = time.monotonic()
        tainted = False  # a frame was damaged: the ones predicted from it are too
        units = 0
        ready = reorder.push(first)
        ssrc = first.ssrc
        try:
            while True:
                for packet, lost_before in ready:
                    if packet.ssrc != ssrc:  # the sender restarted: drop its half frame
                        ssrc, depacketizer = packet.ssrc, Depacketizer(self.settings.codec)
                        clock.restart()
                    sniff_rtp_payload(self.sniffer, packet.payload)
                    self._check_codec()
                    for unit in depacketizer.push(packet.payload, packet.timestamp,
                                                  packet.marker, lost_before):
                        data = prefix + unit.data if prefix else unit.data
                        tainted = unit.damaged or (tainted and not unit.keyframe)
                        if not unit.data:  # a frame lost whole, counted once video came
                            if units:
                                yield Unit(b"", None, True)
                            continue
                        units += 1
                        yield Unit(data, clock.extend(unit.timestamp), tainted)
                self.counters.unsupported += depacketizer.unsupported
                depacketizer.unsupported = 0
                ready = []
                datagram = self._receive(sock, reorder, last_heard, timeout_s)
                if datagram is None:
                    if self.should_stop():
                        return
                    ready = reorder.expire()
                    if not ready and time.monotonic() - last_heard >= timeout_s:
                        if not units:
                            raise self._no_video()
                        return
                    continue
                last_heard = time.monotonic()
                try:
                    packet = parse_rtp(datagram)
                except NotRtp:
                    self.counters.not_rtp += 1
                    continue
                if packet.payload_type != self.settings.payload_type:
                    self.counters.other_payload_types += 1
                    continue
                ready = reorder.push(packet, last_heard)
        finally:
            self.counters.unsupported += depacketizer.unsupported

    def _receive(self, sock: socket.socket, reorder: ReorderBuffer, last_heard: float,
                 timeout_s: float) -> bytes | None:
        """One datagram, or None after a short wait (to expire a gap, or to notice that
        the stream went quiet or the run stops)."""
        wait = reorder.wait_s / 2 if reorder.waiting() else _POLL_S
        wait = max(0.001, min(wait, last_heard + timeout_s - time.monotonic()))
        sock.settimeout(wait)
        try:
            return sock.recv(65536)
        except TimeoutError:
            return None

    def _no_video(self) -> StreamError:
        """Packets of the video's payload type came, but not one frame of video."""
        codec = self.settings.codec.upper().replace("H", "H.")
        return StreamError(
            f"{self.name}: RTP packets of payload type {self.settings.payload_type} arrive "
            f"but hold no {codec} video (audio, or another codec?)", self.format_hint)

    def _check_codec(self) -> None:
        seen = self.sniffer.looks_like()
        if seen is not None and seen != self.settings.codec:
            raise StreamError(
                f"{self.name}: the stream is {seen.upper()}, not {self.settings.codec.upper()}",
                f"give --codec {seen}",
            )


class _ExtendedClock:
    """RTP timestamps (32 bits, wrapping, starting anywhere) as ticks since the first one;
    a sender that restarts continues from where the previous one stopped."""

    def __init__(self, start_ticks: int = 0) -> None:
        self._last: int | None = None
        self._ticks = start_ticks

    def extend(self, timestamp: int) -> int:
        if self._last is not None:
            step = (timestamp - self._last) & 0xFFFFFFFF
            self._ticks += step - (1 << 32) if step >= 1 << 31 else step
        self._last = timestamp
        return self._ticks

    def restart(self) -> None:
        self._last = None
