"""Live rtp:// input with real senders on loopback: GStreamer exactly as a PX4 companion
computer sends (`rtph264pay ! udpsink`), FFmpeg's RTP muxer with its SDP, H.265, loss and
reordering through a proxy, a sender that stops and returns, and what is not our stream."""

from __future__ import annotations

import random
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

from conftest import CLIP, load_sample_script
from live_tools import Aerovis, agreement, encode_clip, file_run, need
from udp_tools import free_udp_port

SENDER = load_sample_script("udp_send")


@pytest.fixture(scope="module")
def clips(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("rtp-clips")
    return {"h264": encode_clip(folder / "short-h264.mp4", "h264", 60),
            "h265": encode_clip(folder / "short-h265.mp4", "h265", 60)}


@pytest.fixture(scope="module")
def file_records() -> list[dict]:
    return file_run(str(CLIP))


@pytest.fixture(scope="module")
def short_records(clips) -> dict[str, list[dict]]:
    """File runs of the short clips (the H.265 one also shows an H.265 file is read)."""
    return {codec: file_run(str(path)) for codec, path in clips.items()}


def gst_send(clip: Path, port: int, codec: str = "h264", payload_type: int = 96) -> None:
    """Stream an MP4 as a PX4 companion computer does: RTP, parameter sets in-band every
    second, to UDP `port`, in real time."""
    parse, pay = ("h264parse", "rtph264pay") if codec == "h264" else ("h265parse", "rtph265pay")
    subprocess.run(
        [need("gst-launch-1.0"), "-q", "filesrc", f"location={clip}", "!", "qtdemux", "!",
         parse, "!", pay, f"pt={payload_type}", "config-interval=1", "!", "udpsink",
         "host=127.0.0.1", f"port={port}"],
        check=True, timeout=60, capture_output=True,
    )


def _receive(port: int, send, *args: str) -> tuple[int, list[dict], str]:
    aerovis = Aerovis(f"rtp://127.0.0.1:{port}", "--timeout", "2", "--live", "every", *args)
    aerovis.wait_until_listening()
    send()
    return aerovis.finish()


def test_gstreamer_rtph264pay_as_px4_sends_it(file_records) -> None:
    """The whole sample clip (High profile, with B-frames) through `rtph264pay`: records in
    display order, with the RTP clock as `t`, agreeing with the file run."""
    port = free_udp_port()
    code, records, stderr = _receive(port, lambda: gst_send(CLIP, port))
    assert code == 4, stderr  # RTP has no end of stream: the sender stopping is a loss
    assert "receiving 1280x720 video" in stderr and "Traceback" not in stderr
    assert "the stream was lost or ended (no video for" in stderr  # not "the sender ended"
    assert len(records) == 150, stderr  # the decoder's held B-frames drained at the end
    assert records[0]["t"] == 0.0
    times = [r["t"] for r in records]
    assert times == sorted(times), "B-frames come out in display order"
    assert agreement(records, file_records) >= 0.95


def test_ffmpeg_rtp_muxer_with_its_sdp(tmp_path: Path, clips, short_records) -> None:
    """`ffmpeg -c copy -f rtp` from an MP4 sends the SPS/PPS only in its SDP: --sdp gives
    them; without it no picture decodes, and the error says to give the SDP."""
    ffmpeg = need("ffmpeg")
    port = free_udp_port()
    command = [ffmpeg, "-hide_banner", "-loglevel", "error", "-re", "-i", str(clips["h264"]), "-c",
               "copy", "-an", "-f", "rtp", "-sdp_file", str(tmp_path / "s.sdp"),
               f"rtp://127.0.0.1:{port}"]
    sdp = tmp_path / "stream.sdp"
    # the SDP is written as the muxer starts: make it once towards an unused port
    subprocess.run([*command[:-1], "-t", "0.1", f"rtp://127.0.0.1:{free_udp_port()}"],
                   check=True, timeout=60)
    text = (tmp_path / "s.sdp").read_text()
    sdp.write_text("\n".join(f"m=video {port} RTP/AVP 96" if line.startswith("m=video")
                             else line for line in text.splitlines()) + "\n")
    assert "sprop-parameter-sets" in sdp.read_text()

    code, records, stderr = _receive(
        port, lambda: subprocess.run(command, check=True, timeout=60), "--sdp", str(sdp))
    assert code == 4 and len(records) >= 58, stderr
    assert agreement(records, short_records["h264"]) >= 0.95

    code, records, stderr = _receive(port, lambda: subprocess.run(command, check=True,
                                                                  timeout=60))
    assert code == 4 and records == [], stderr
    last = stderr.strip().splitlines()[-1]
    assert "no picture decodes" in last and "--sdp FILE" in last


def test_h265_over_rtp(clips, short_records) -> None:
    expected = short_records["h265"]
    assert len(expected) == 60
    port = free_udp_port()
    code, records, stderr = _receive(port, lambda: gst_send(clips["h265"], port, "h265"),
                                     "--codec", "h265")
    assert code == 4, stderr
    assert len(records) >= 58 and records[0]["t"] == 0.0, stderr
    assert agreement(records, expected) >= 0.95


class _Proxy:
    """Forwards datagrams to `target`, dropping every `drop_every`-th one and swapping a
    share of neighbours."""

    def __init__(self, target: int, drop_every: int, swap: float, seed: int = 11) -> None:
        self.port = free_udp_port()
        self._in = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._in.bind(("127.0.0.1", self.port))
        self._in.settimeout(0.2)
        self._out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._target, self._drop_every, self._swap = ("127.0.0.1", target), drop_every, swap
        self.seen = 0
        self._random = random.Random(seed)
        self._stop = threading.Event()
        self.dropped = self.swapped = 0
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        held: bytes | None = None
        while not self._stop.is_set():
            try:
                data = self._in.recv(65536)
            except TimeoutError:
                if held is not None:
                    self._out.sendto(held, self._target)
                    held = None
                continue
            self.seen += 1
            if self._drop_every and self.seen % self._drop_every == 0:
                self.dropped += 1
                continue
            if held is None and self._random.random() < self._swap:
                held = data  # sent after the next one
                continue
            self._out.sendto(data, self._target)
            if held is not None:
                self._out.sendto(held, self._target)
                held, self.swapped = None, self.swapped + 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self._in.close()


def test_reordered_packets_are_put_back_in_order(clips, short_records) -> None:
    expected = short_records["h264"]
    port = free_udp_port()
    proxy = _Proxy(port, drop_every=0, swap=0.05)
    try:
        code, records, stderr = _receive(port, lambda: gst_send(clips["h264"], proxy.port))
    finally:
        proxy.close()
    assert proxy.swapped > 10
    assert code == 4, stderr
    assert len(records) == 60, stderr
    assert agreement(records, expected) >= 0.95
    assert "0 lost" in stderr and "reordered (put back in order)" in stderr
    assert "broken frame" not in stderr


def test_lost_packets_are_counted_and_their_frames_skipped(clips, short_records) -> None:
    expected = short_records["h264"]
    port = free_udp_port()
    proxy = _Proxy(port, drop_every=150, swap=0.02)
    try:
        code, records, stderr = _receive(port, lambda: gst_send(clips["h264"], proxy.port))
    finally:
        proxy.close()
    assert proxy.dropped > 0
    assert code == 4 and "Traceback" not in stderr, stderr
    assert f"{proxy.dropped} lost" in stderr
    assert "broken frame(s) (lost or damaged packets)" in stderr
    assert 15 <= len(records) < 60, f"{proxy.seen} packets: {stderr}"
    assert agreement(records, expected) >= 0.95, "frames damaged by a loss are not shown"


def test_a_sender_that_stops_and_returns(clips) -> None:
    port = free_udp_port()

    def twice() -> None:
        gst_send(clips["h264"], port)
        time.sleep(2.5)  # longer than --timeout: aerovis loses the stream, listens again
        gst_send(clips["h264"], port)

    code, records, stderr = _receive(port, twice, "--reconnect", "2", "--timeout", "1.5")
    assert code == 4, stderr
    assert "listening again" in stderr and "back: receiving 1280x720 video" in stderr
    assert len(records) >= 110
    times = [r["t"] for r in records]
    assert times == sorted(times) and times[-1] > 4.0, "t goes on after the reconnect"


def test_wrong_payload_type_is_named(clips) -> None:
    port = free_udp_port()
    code, records, stderr = _receive(port, lambda: gst_send(clips["h264"], port,
                                                            payload_type=97))
    assert code == 4 and records == [], stderr
    last = stderr.strip().splitlines()[-1]
    assert last == (f"aerovis: error: rtp://127.0.0.1:{port}: RTP packets arrive with "
                    "payload type 97, not 96; give --rtp-payload-type 97 (or the sender's "
                    "SDP with --sdp FILE)")
    code, records, stderr = _receive(port, lambda: gst_send(clips["h264"], port,
                                                            payload_type=97),
                                     "--rtp-payload-type", "97")
    assert code == 4 and len(records) == 60, stderr


def test_codec_h265_on_an_h264_stream_is_named(clips) -> None:
    port = free_udp_port()
    code, records, stderr = _receive(port, lambda: gst_send(clips["h264"], port),
                                     "--codec", "h265")
    assert code == 4 and records == [], stderr
    assert stderr.strip().splitlines()[-1].endswith(
        "the stream is H264, not H265; give --codec h264")


def test_mpegts_datagrams_on_an_rtp_port_are_named(clips) -> None:
    port = free_udp_port()
    frames = SENDER.read_frames(clips["h264"])
    code, records, stderr = _receive(
        port, lambda: SENDER.send(frames[:30], f"udp://127.0.0.1:{port}", "mpegts"))
    assert code == 4 and records == [], stderr
    last = stderr.strip().splitlines()[-1]
    assert "none is an RTP packet" in last and "they look like MPEG-TS: read them as udp://" in last


def test_an_rtp_stream_that_is_not_video(clips) -> None:
    """RTP audio (Opus) on the video's payload type: no picture decodes, said so."""
    port = free_udp_port()

    def audio() -> None:
        subprocess.run([need("gst-launch-1.0"), "-q", "audiotestsrc", "num-buffers=150", "!",
                        "opusenc", "!", "rtpopuspay", "pt=96", "!", "udpsink",
                        "host=127.0.0.1", f"port={port}"], check=True, timeout=60,
                       capture_output=True)

    code, records, stderr = _receive(port, audio)
    assert code == 4 and records == [], stderr
    assert "Traceback" not in stderr
    last = stderr.strip().splitlines()[-1]
    assert last.startswith(f"aerovis: error: rtp://127.0.0.1:{port}: ")
    assert "arrive but hold no H.264 video" in last or "no picture decodes" in last, last
