"""Live UDP input and output with a real sender on loopback: MPEG-TS and raw H.264, loss,
garbage, a sender that stops or changes resolution, and datagrams out."""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import jsonschema
import numpy as np
import pytest

from aerovis.schemas import load_schema
from aerovis.sources.live import Timeline

from conftest import CLIP, frame_lines, load_sample_script
from live_tools import Aerovis
from udp_tools import Receiver, Relay, free_udp_port

SENDER = load_sample_script("udp_send")
CLIP_FRAMES = SENDER.read_frames(CLIP)


def _start_aerovis(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "aerovis", "detect", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "NO_COLOR": "1"},
    )


def _send_later(url: str, delay: float = 0.7, **kwargs) -> threading.Thread:
    def run() -> None:
        time.sleep(delay)
        SENDER.send(CLIP_FRAMES, url, **kwargs)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def _run_stream(port: int, *args: str, send_port: int | None = None, **send_kwargs):
    listener = Aerovis(f"udp://127.0.0.1:{port}", "--timeout", "2", *args)
    listener.wait_until_listening()
    sender = _send_later(f"udp://127.0.0.1:{send_port or port}", delay=0.0, **send_kwargs)
    result = listener.finish()
    sender.join(timeout=30)
    return result


@pytest.fixture(scope="module")
def file_records() -> list[dict]:
    result = subprocess.run([sys.executable, "-m", "aerovis", "detect", str(CLIP), "-q"],
                            capture_output=True, text=True, check=True)
    return frame_lines(result.stdout)


def _same(ours: list[dict], theirs: list[dict]) -> bool:
    return len(ours) == len(theirs) and all(
        abs(a["center"][0] - b["center"][0]) < 3 and abs(a["center"][1] - b["center"][1]) < 3
        for a, b in zip(ours, theirs, strict=True)
    )


@pytest.mark.parametrize("keyframe_every", [30, 100_000], ids=["keyframe-each-second",
                                                          "one-keyframe"])
@pytest.mark.parametrize("stream_format", ["mpegts", "h264"])
def test_every_frame_of_a_stream_becomes_a_record_from_the_first_keyframe(
    stream_format: str, keyframe_every: int, file_records,
) -> None:
    """3 s of video sent after aerovis listens: the first frame (the only keyframe, in the
    second case) is the first record, and at least 88 of the 90 frames arrive."""
    port = free_udp_port()
    code, records, stderr = _run_stream(port, "--live", "every", "--format", stream_format,
                                        stream_format=stream_format, count=90,
                                        keyframe_every=keyframe_every)
    assert code == 4, stderr  # the sender stopped: UDP cannot tell that from a lost link
    assert "receiving 1280x720 video" in stderr and "was lost or ended" in stderr
    assert "Traceback" not in stderr
    assert len(records) >= 88, stderr
    assert f"aerovis: {len(records)} frames, " in stderr
    assert all(r["dropped"] == 0 for r in records)
    assert [r["frame"] for r in records] == list(range(len(records)))
    if stream_format == "mpegts":
        assert records[0]["t"] == 0.0  # the sender's first frame
    validator = jsonschema.Draft202012Validator(load_schema())
    for record in records:
        validator.validate(record)
    # MPEG-TS frames carry the sender's clock; raw H.264 has none, so count from the first.
    in_file = [round(r["t"] * 30) if stream_format == "mpegts" else i
               for i, r in enumerate(records)]
    same = sum(_same(r["detections"], file_records[i]["detections"])
               for r, i in zip(records, in_file, strict=True))
    assert same / len(records) >= 0.95, "records line up with the clip from its first frame"


def test_a_stream_joined_mid_way_counts_the_frames_before_its_first_keyframe() -> None:
    port, relay_port = free_udp_port(), free_udp_port()
    relay = Relay(relay_port, port, drop=0.0, skip_first_s=0.5)  # joins about frame 15
    try:
        code, records, stderr = _run_stream(port, "--live", "every", "--format", "mpegts",
                                            send_port=relay_port, stream_format="mpegts",
                                            count=60)
    finally:
        relay.close()
    assert code == 4, stderr
    assert records and records[0]["t"] == 1.0, "the first record is the second keyframe"
    assert len(records) >= 28
    assert "frame(s) that arrived before the first keyframe (joined mid-stream)" in stderr


def test_a_stream_whose_keyframe_never_arrives_says_so() -> None:
    port, relay_port = free_udp_port(), free_udp_port()
    relay = Relay(relay_port, port, drop=0.0, skip_first_s=0.4)  # the only keyframe is lost
    try:
        code, records, stderr = _run_stream(port, "--live", "every", "--format", "mpegts",
                                            send_port=relay_port, stream_format="mpegts",
                                            count=25)
    finally:
        relay.close()
    assert code == 4 and records == []
    last = stderr.strip().splitlines()[-1]
    assert "data arrives but no picture decodes from it" in last and "no keyframe came" in last
    assert "joined mid-stream" not in stderr, "the count is in the error line, not twice"


def test_latest_policy_counts_skipped_frames() -> None:
    port = free_udp_port()
    slow = Path(__file__).parent / "slow.yaml"
    code, records, stderr = _run_stream(port, "--pipeline", str(slow), stream_format="mpegts")
    assert code == 4, stderr
    assert records and sum(r["dropped"] for r in records) > 0
    # each record's frame number counts the skipped frames too
    for before, after in itertools.pairwise(records):
        assert after["frame"] - before["frame"] == after["dropped"] + 1


def test_packet_loss_does_not_stop_the_stream() -> None:
    port, relay_port = free_udp_port(), free_udp_port()
    relay = Relay(relay_port, port, drop=0.03)
    try:
        code, records, stderr = _run_stream(port, "--live", "every", send_port=relay_port,
                                            stream_format="mpegts")
    finally:
        relay.close()
    assert relay.dropped > 0
    assert code == 4 and "Traceback" not in stderr
    assert len(records) >= 60
    assert "broken frame(s) (lost or damaged packets)" in stderr


def test_no_sender_exits_4_after_the_timeout() -> None:
    started = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "aerovis", "detect", f"udp://127.0.0.1:{free_udp_port()}",
         "--timeout", "1", "--reconnect", "1"],
        capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 4
    assert result.stdout == ""
    assert "never started" in result.stderr
    # Nothing came yet: not "lost"; and a listener listens again at once (no backoff).
    assert ("nothing from udp://127.0.0.1:" in result.stderr
            and "for 1 s; listening again (0 retries left)" in result.stderr)
    assert "Traceback" not in result.stderr
    assert time.monotonic() - started < 20


@pytest.mark.parametrize("stream_format", ["auto", "mpegts", "h264"])
def test_garbage_datagrams_are_named_as_not_video(stream_format: str) -> None:
    port = free_udp_port()
    process = _start_aerovis(f"udp://127.0.0.1:{port}", "--timeout", "2",
                             "--format", stream_format)
    noise = np.random.default_rng(3)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        # Until aerovis gives up: on a loaded machine its start-up alone can take seconds.
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and process.poll() is None:
            sock.sendto(noise.integers(0, 256, 1316, dtype=np.uint8).tobytes(),
                        ("127.0.0.1", port))
            time.sleep(0.002)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 4, stderr
    assert stdout == ""
    assert "Traceback" not in stderr
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("aerovis: error: ") and "never started" not in last
    assert "data arrives" in last and "is not video" in last


def test_a_resolution_change_mid_stream_is_followed() -> None:
    port = free_udp_port()
    code, records, stderr = _run_stream(port, "--live", "every", "--format", "h264",
                                        stream_format="h264", resize_at=90)
    assert code == 4, stderr
    assert "resolution changed to 640x360" in stderr
    late = [r for r in records if r["t"] is not None and r["frame"] > 70]
    assert any(r["detections"] for r in late)


def test_out_udp_sends_each_line_as_a_datagram(tmp_path: Path) -> None:
    receiver = Receiver()
    try:
        out = tmp_path / "det.jsonl"
        result = subprocess.run(
            [sys.executable, "-m", "aerovis", "detect", str(CLIP), "--max-frames", "20", "-q",
             "--out", str(out), "--out", f"udp://127.0.0.1:{receiver.port}"],
            capture_output=True, text=True, timeout=60,
        )
        time.sleep(0.3)
    finally:
        receiver.close()
    assert result.returncode == 0, result.stderr
    lines = out.read_text().splitlines(keepends=True)
    assert [d.decode() for d in receiver.datagrams] == lines


def test_a_line_too_long_for_a_datagram_is_reported(tmp_path: Path) -> None:
    image = np.full((720, 1280, 3), 90, np.uint8)
    for y in range(10, 710, 20):
        for x in range(10, 1270, 20):
            cv2.rectangle(image, (x, y), (x + 8, y + 8), (0, 0, 230), -1)
    picture = tmp_path / "dots.png"
    cv2.imwrite(str(picture), image)
    pipeline = tmp_path / "dots.yaml"
    pipeline.write_text("version: 1\nstages:\n"
                        "  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]]]}\n"
                        "  - contours: {}\n  - emit: {label: dot}\n")
    receiver = Receiver()
    try:
        result = subprocess.run(
            [sys.executable, "-m", "aerovis", "detect", str(picture), "-p", str(pipeline),
             "--out", f"udp://127.0.0.1:{receiver.port}"],
            capture_output=True, text=True, timeout=60,
        )
    finally:
        receiver.close()
    assert result.returncode == 0
    assert len(result.stdout) > 65507  # stdout still has the whole line
    assert "more than a UDP datagram holds" in result.stderr
    assert receiver.datagrams == []


def test_reconnect_brings_a_stream_back_after_a_pause() -> None:
    port = free_udp_port()
    listener = Aerovis(f"udp://127.0.0.1:{port}", "--timeout", "1.5", "--reconnect", "3",
                         "--live", "every", "--format", "mpegts")
    listener.wait_until_listening()
    first = _send_later(f"udp://127.0.0.1:{port}", delay=0.0, stream_format="mpegts", count=60)
    first.join(timeout=30)
    time.sleep(2.5)  # silence: aerovis loses the stream and listens again
    second = _send_later(f"udp://127.0.0.1:{port}", delay=0.0, stream_format="mpegts", count=60)
    code, records, stderr = listener.finish()
    second.join(timeout=30)
    assert code == 4, stderr
    assert "listening again" in stderr and "back: receiving 1280x720 video" in stderr
    assert len(records) > 40


def test_a_sender_that_restarts_does_not_send_t_back() -> None:
    # The second sender's clock starts over: t went back to the first frame's, and a
    # `cleared` rule waiting 0.5 s after the last sighting never fired.
    port = free_udp_port()
    listener = Aerovis(f"udp://127.0.0.1:{port}", "--timeout", "4", "--live", "every",
                       "--format", "mpegts")
    listener.wait_until_listening()
    _send_later(f"udp://127.0.0.1:{port}", delay=0.0, stream_format="mpegts",
                count=30).join(timeout=30)
    time.sleep(1.0)
    _send_later(f"udp://127.0.0.1:{port}", delay=0.0, stream_format="mpegts",
                count=30).join(timeout=30)
    code, records, stderr = listener.finish()
    assert code == 4, stderr  # lost after the second sender (UDP has no end)
    times = [r["t"] for r in records]
    assert len(times) >= 50, stderr
    steps = [b - a for a, b in itertools.pairwise(times)]
    assert min(steps) > 0, times  # the second sender's frames follow the first's
    assert sorted(steps)[-2] < 0.2  # ... and each sender's keep their own spacing


def test_the_timeline_places_a_clock_that_starts_over_after_the_last_frame() -> None:
    timeline = Timeline()
    placed = [timeline.place(t, wall) for t, wall in
              ((1.4, 10.0), (1.433, 10.033), (1.4, 12.0), (1.433, 12.033), (None, 12.1))]
    assert placed == [1.4, 1.433, 3.4, 3.433, None]
    same = Timeline()  # an RTP sender's restart gave its first frame the last one's time
    assert [same.place(5.0, 0.0), same.place(5.0, 3.0), same.place(5.033, 3.033)] == [
        5.0, 8.0, 8.033]
    ahead = Timeline()  # a clock that runs ahead of the wall is its own
    assert [ahead.place(t, 0.0) for t in (0.0, 0.5, 1.0)] == [0.0, 0.5, 1.0]


def test_max_frames_ends_a_live_run_normally() -> None:
    port = free_udp_port()
    code, records, stderr = _run_stream(port, "--live", "every", "--max-frames", "5",
                                        "--start", "3", "--stride", "2",
                                        stream_format="mpegts")
    assert code == 0, stderr
    assert len(records) == 5
    frames = [r["frame"] for r in records]
    assert frames[0] >= 3 and all(b - a == 2 for a, b in itertools.pairwise(frames))


def test_a_finite_stream_read_to_its_last_frame_with_max_frames_exits_0() -> None:
    port = free_udp_port()
    code, records, stderr = _run_stream(port, "--live", "every", "--max-frames", "60",
                                        stream_format="mpegts", count=60)
    assert code == 0, stderr
    assert len(records) == 60 and records[0]["t"] == 0.0
    assert "aerovis: 60 frames, " in stderr and "error" not in stderr


@pytest.mark.parametrize("stream_format", ["mpegts", "h264"])
def test_the_pictures_a_reordering_decoder_holds_come_out_at_the_end(
        stream_format: str) -> None:
    # With B-frames the decoder keeps the last pictures until a reference follows; when the
    # stream goes quiet they are drained, not lost (58 of 60 before).
    port = free_udp_port()
    code, records, stderr = _run_stream(port, "--live", "every", "--max-frames", "60",
                                        stream_format=stream_format, count=60, bframes=2)
    assert code == 0, stderr
    assert [r["frame"] for r in records] == list(range(60))


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="needs the ffmpeg command")
def test_joining_a_fast_stream_whose_tables_are_rare_finds_its_video(tmp_path: Path) -> None:
    # MPEG-TS names its streams only in its PAT and PMT. At 5 Mbit/s with those tables every
    # 2 s, a probe of 32 kB (52 ms) joined between them saw no video track.
    clip = tmp_path / "fast.mp4"
    subprocess.run(["ffmpeg", "-v", "error", "-f", "lavfi", "-i",
                    "testsrc2=size=640x360:rate=30", "-t", "3", "-c:v", "libx264", "-preset",
                    "ultrafast", "-b:v", "5M", "-minrate", "5M", "-maxrate", "5M",
                    "-bufsize", "2M", "-g", "15", str(clip)], check=True, timeout=120)
    port = free_udp_port()
    sender = subprocess.Popen(
        ["ffmpeg", "-v", "error", "-nostdin", "-re", "-stream_loop", "3", "-i", str(clip),
         "-c", "copy", "-f", "mpegts", "-pat_period", "2", "-sdt_period", "2",
         f"udp://127.0.0.1:{port}?pkt_size=1316"])
    try:
        time.sleep(1.4)  # join between two tables
        listener = Aerovis(f"udp://127.0.0.1:{port}", "--timeout", "4", "--max-frames", "20",
                           "-p", "red-obstacle-paper")
        code, records, stderr = listener.finish()
    finally:
        sender.kill()
        sender.wait(timeout=10)
    assert code == 0, stderr
    assert len(records) == 20


def test_a_stream_lost_before_max_frames_exits_4_after_its_summary() -> None:
    port = free_udp_port()
    code, records, stderr = _run_stream(port, "--live", "every", "--max-frames", "100",
                                        stream_format="h264", count=45)
    assert code == 4, stderr
    assert 43 <= len(records) <= 45
    lines = stderr.strip().splitlines()
    assert any("was lost or ended" in line for line in lines)
    assert lines[-1].startswith(f"aerovis: {len(records)} frames, ")


def test_sigterm_while_receiving_stops_after_the_frame_in_hand() -> None:
    port = free_udp_port()
    listener = Aerovis(f"udp://127.0.0.1:{port}", "--timeout", "5", "--live", "every")
    listener.wait_until_listening()
    sender = _send_later(f"udp://127.0.0.1:{port}", delay=0.0, stream_format="mpegts",
                         count=150)
    deadline = time.monotonic() + 30
    while not any("receiving" in line for line in listener.stderr_lines):
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.5)
    listener.process.send_signal(signal.SIGTERM)
    code, records, stderr = listener.finish()
    sender.join(timeout=30)
    assert code == 143, stderr
    assert 1 <= len(records) < 150
    assert stderr.strip().splitlines()[-1].endswith("(terminated by SIGTERM)")
    assert "Traceback" not in stderr
