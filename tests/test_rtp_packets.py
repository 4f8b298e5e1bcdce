"""The RTP receiver's parts on hand-made packets: header parsing, the reorder buffer
(reordering, loss, duplicates, late packets, sequence wrap, a restarted sender), H.264 and
H.265 depacketising (single NAL, STAP-A/AP, FU-A/FU, a fragment cut by loss), the codec
sniffer and the SDP reader."""

from __future__ import annotations

import base64
import random
import socket
import struct

import pytest

from aerovis.errors import UsageError
from aerovis.sources.nal import CodecSniffer
from aerovis.sources.rtp_packets import NotRtp, ReorderBuffer, RtpPacket, parse_rtp
from aerovis.sources.rtp_payload import Depacketizer
from aerovis.sources.sdp import parse_sdp
from aerovis.sources.tcp import TcpSource

from conftest import load_sample_script

SPS = bytes([0x67, 0x42, 0xC0, 0x1E, 0xDA, 0x02, 0x80])
PPS = bytes([0x68, 0xCE, 0x3C, 0x80])
IDR = bytes([0x65, 0x88, 0x84]) + bytes(range(200))


def _datagram(seq: int, ts: int = 0, pt: int = 96, marker: bool = False, payload: bytes = b"x",
              csrcs: int = 0, extension: bytes | None = None, padding: int = 0) -> bytes:
    first = 0x80 | csrcs | (0x10 if extension is not None else 0) | (0x20 if padding else 0)
    data = struct.pack("!BBHII", first, pt | (0x80 if marker else 0), seq, ts, 1234)
    data += bytes(4 * csrcs)
    if extension is not None:
        data += struct.pack("!HH", 0xBEDE, len(extension) // 4) + extension
    data += payload
    if padding:
        data += bytes(padding - 1) + bytes([padding])
    return data


def _packet(seq: int, ssrc: int = 1) -> RtpPacket:
    return RtpPacket(96, False, seq & 0xFFFF, 0, ssrc, bytes([seq & 0xFF]))


def test_header_with_csrcs_extension_and_padding() -> None:
    packet = parse_rtp(_datagram(7, ts=90000, marker=True, payload=b"\x65abc", csrcs=2,
                                 extension=bytes(8), padding=3))
    assert (packet.sequence, packet.timestamp, packet.marker, packet.payload_type) == \
        (7, 90000, True, 96)
    assert packet.payload == b"\x65abc"


@pytest.mark.parametrize("datagram", [b"\x47" + bytes(187), b"\x80\xc8" + bytes(30), b"\x80"])
def test_what_is_not_rtp(datagram: bytes) -> None:
    with pytest.raises(NotRtp):
        parse_rtp(datagram)  # MPEG-TS, an RTCP sender report, too short


def test_reordered_packets_come_out_in_order_across_the_wrap() -> None:
    buffer = ReorderBuffer()
    order = [65533, 65535, 65534, 0, 2, 1, 3]
    out = [p.sequence for seq in order for p, _ in buffer.push(_packet(seq), now=0.0)]
    assert out == [65533, 65534, 65535, 0, 1, 2, 3]
    assert buffer.counters.reordered == 2 and buffer.counters.lost == 0


def test_a_gap_that_does_not_fill_is_lost_after_the_wait() -> None:
    buffer = ReorderBuffer(wait_s=0.03)
    assert [p.sequence for p, _ in buffer.push(_packet(10), now=0.0)] == [10]
    assert buffer.push(_packet(13), now=0.001) == []
    assert buffer.waiting()
    ready = buffer.expire(now=0.05)
    assert [(p.sequence, lost) for p, lost in ready] == [(13, True)]
    assert buffer.counters.lost == 2
    assert buffer.push(_packet(11), now=0.06) == []  # too late now
    assert buffer.counters.late == 1
    assert [p.sequence for p, _ in buffer.push(_packet(14), now=0.07)] == [14]
    assert buffer.push(_packet(14), now=0.08) == []  # a copy of one handed on already
    assert buffer.counters.late == 2
    assert buffer.push(_packet(16), now=0.09) == []
    assert buffer.push(_packet(16), now=0.091) == []  # a copy of one held
    assert buffer.counters.duplicates == 1


def test_a_restarted_sender_is_not_counted_as_loss() -> None:
    buffer = ReorderBuffer()
    buffer.push(_packet(100), now=0.0)
    assert [p.sequence for p, _ in buffer.push(_packet(40000), now=0.01)] == [40000]
    assert buffer.counters.lost == 0 and buffer.counters.restarts == 1
    assert [p.sequence for p, _ in buffer.push(_packet(7, ssrc=2), now=0.02)] == [7]


def _fu_a(nal: bytes, size: int) -> list[bytes]:
    """FU-A fragments of `nal`, `size` bytes of it each."""
    body, parts = nal[1:], []
    for begin in range(0, len(body), size):
        start, end = begin == 0, begin + size >= len(body)
        header = (0x80 if start else 0) | (0x40 if end else 0) | (nal[0] & 0x1F)
        parts.append(bytes([(nal[0] & 0xE0) | 28, header]) + body[begin:begin + size])
    return parts


def test_h264_stap_a_and_fu_a_make_one_access_unit() -> None:
    stap = bytes([24]) + struct.pack("!H", len(SPS)) + SPS + struct.pack("!H", len(PPS)) + PPS
    depacketizer = Depacketizer("h264")
    fragments = _fu_a(IDR, 64)
    units = depacketizer.push(stap, 3000, False, False)
    for i, fragment in enumerate(fragments):
        units += depacketizer.push(fragment, 3000, i == len(fragments) - 1, False)
    assert len(units) == 1
    unit = units[0]
    assert unit.data == b"".join(b"\x00\x00\x00\x01" + n for n in (SPS, PPS, IDR))
    assert unit.keyframe and not unit.damaged and unit.timestamp == 3000


def test_a_lost_fragment_damages_its_frame_and_the_next_frame_is_whole() -> None:
    depacketizer = Depacketizer("h264")
    fragments = _fu_a(IDR, 64)
    units = depacketizer.push(fragments[0], 0, False, False)
    units += depacketizer.push(fragments[2], 0, True, True)  # fragment 1 lost
    units += depacketizer.push(bytes([0x41, 0x9A, 1, 2, 3]), 3000, True, False)
    assert [(u.damaged, u.keyframe) for u in units] == [(True, False), (False, False)]


def test_a_lost_marker_packet_ends_the_frame_at_the_next_timestamp() -> None:
    depacketizer = Depacketizer("h264")
    units = depacketizer.push(bytes([0x41, 1]), 0, False, False)
    units += depacketizer.push(bytes([0x41, 2]), 3000, True, False)
    assert [u.timestamp for u in units] == [0, 3000]


def test_h265_aggregation_and_fragmentation_units() -> None:
    vps, sps = bytes([0x40, 0x01, 0x0C, 0x01]), bytes([0x42, 0x01, 0x01, 0x01])
    idr = bytes([0x26, 0x01]) + bytes(range(100))  # IDR_W_RADL
    ap = bytes([48 << 1, 0x01]) + b"".join(struct.pack("!H", len(n)) + n for n in (vps, sps))
    first = bytes([49 << 1, 0x01, 0x80 | 19]) + idr[2:50]
    last = bytes([49 << 1, 0x01, 0x40 | 19]) + idr[50:]
    depacketizer = Depacketizer("h265")
    units = depacketizer.push(ap, 0, False, False) + depacketizer.push(first, 0, False, False)
    units += depacketizer.push(last, 0, True, False)
    assert len(units) == 1 and units[0].keyframe and not units[0].damaged
    assert units[0].data == b"".join(b"\x00\x00\x00\x01" + n for n in (vps, sps, idr))


def test_the_sniffer_tells_the_codecs_apart() -> None:
    h264, h265 = CodecSniffer(), CodecSniffer()
    h264.see(SPS)
    h264.see(PPS)
    h265.see(bytes([0x40, 0x01, 0x0C]))
    h265.see(bytes([0x28, 0x01, 0xAF]))  # an H.265 IDR_N_LP slice: not an H.264 PPS
    assert (h264.looks_like(), h265.looks_like()) == ("h264", "h265")


def test_sdp_from_ffmpeg() -> None:
    sprop = ",".join(base64.b64encode(n).decode() for n in (SPS, PPS))
    video = parse_sdp("v=0\r\no=- 0 0 IN IP4 127.0.0.1\r\ns=No Name\r\nc=IN IP4 127.0.0.1\r\n"
                      "t=0 0\r\nm=video 5600 RTP/AVP 96\r\nb=AS:2000\r\n"
                      "a=rtpmap:96 H264/90000\r\na=fmtp:96 packetization-mode=1; "
                      f"sprop-parameter-sets={sprop}; profile-level-id=42C01E\r\n")
    assert (video.port, video.payload_type, video.codec, video.clock_rate) == \
        (5600, 96, "h264", 90000)
    assert video.parameter_sets == (SPS, PPS)


def test_sdp_of_audio_only_is_refused() -> None:
    with pytest.raises(UsageError, match="no `m=video"):
        parse_sdp("v=0\nm=audio 5004 RTP/AVP 0\n")
    with pytest.raises(UsageError, match="is VP8, which aerovis does not read"):
        parse_sdp("v=0\nm=video 5004 RTP/AVP 97\na=rtpmap:97 VP8/90000\n")


def test_random_packets_never_break_the_receiver() -> None:
    """Random payloads, sequence numbers and markers through the reorder buffer and both
    depacketisers: no exception, and every access unit is Annex B or a lost-frame marker."""
    rng = random.Random(5)
    for codec in ("h264", "h265"):
        buffer, depacketizer = ReorderBuffer(), Depacketizer(codec)
        for i in range(3000):
            payload = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
            packet = RtpPacket(96, rng.random() < 0.2, (i + rng.randrange(-3, 4)) & 0xFFFF,
                               3000 * (i // 7), 1, payload)
            for ready, lost in buffer.push(packet, now=i * 0.001):
                for unit in depacketizer.push(ready.payload, ready.timestamp, ready.marker,
                                              lost):
                    assert unit.data == b"" or unit.data.startswith(b"\x00\x00\x00\x01")


def test_damaged_pave_headers_are_skipped_to_the_next_frame() -> None:
    """Junk between PaVE frames (a damaged header): the parser finds the next signature,
    counts the resync and marks the frame after it damaged."""
    serve = load_sample_script("tcp_serve")
    frames = [serve.pave_header(5, n, 1000 + 33 * n, 640, 360, n == 0) + bytes([n]) * 5
              for n in range(6)]
    stream = b"".join(frames[:3]) + b"PaVjunk!" * 3 + b"".join(frames[3:])
    left, right = socket.socketpair()
    try:
        right.sendall(stream)
        right.close()
        source = TcpSource("tcp://127.0.0.1:5555", framing="pave", timeout_s=1)
        units = list(source._pave_units(left, bytearray(), 1.0))
    finally:
        left.close()
    assert [u.data for u in units] == [bytes([n]) * 5 for n in range(6)]
    assert [u.pts for u in units] == [1000 + 33 * n for n in range(6)]
    assert [u.damaged for u in units] == [False, False, False, True, False, False]
    assert source.resyncs == 1 and source.end_reason is not None
