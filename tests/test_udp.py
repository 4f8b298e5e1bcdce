"""Live UDP input and output with a real sender on loopback: MPEG-TS and raw H.264, loss,
garbage, a sender that stops or changes resolution, and datagrams out."""

from __future__ import annotations

import itertools
import json
import os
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

from conftest import CLIP, load_sample_script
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
    process = _start_aerovis(f"udp://127.0.0.1:{port}", "--timeout", "2", *args)
    sender = _send_later(f"udp://127.0.0.1:{send_port or port}", **send_kwargs)
    stdout, stderr = process.communicate(timeout=90)
    sender.join(timeout=30)
    records = [json.loads(line) for line in stdout.splitlines()]
    return process.returncode, records, stderr


@pytest.fixture(scope="module")
def file_records() -> list[dict]:
    result = subprocess.run([sys.executable, "-m", "aerovis", "detect", str(CLIP), "-q"],
                            capture_output=True, text=True, check=True)
    return [json.loads(line) for line in result.stdout.splitlines()]


def _same(ours: list[dict], theirs: list[dict]) -> bool:
    return len(ours) == len(theirs) and all(
        abs(a["center"][0] - b["center"][0]) < 3 and abs(a["center"][1] - b["center"][1]) < 3
        for a, b in zip(ours, theirs, strict=True)
    )


def _agreement(records: list[dict], file_records: list[dict]) -> float:
    """Share of consecutive stream records whose detections match the file's frames, at the
    offset where they match best (raw H.264 has no timestamps to align by, and reception
    starts a little after the first frame)."""
    best = 0.0
    for offset in range(len(file_records) - len(records) + 1):
        same = sum(_same(r["detections"], file_records[offset + i]["detections"])
                   for i, r in enumerate(records))
        best = max(best, same / len(records))
    return best


@pytest.mark.parametrize("stream_format", ["mpegts", "h264"])
def test_stream_detections_match_the_file(stream_format: str, file_records) -> None:
    port = free_udp_port()
    code, records, stderr = _run_stream(port, "--live", "every", "--format", stream_format,
                                        stream_format=stream_format)
    assert code == 4, stderr  # the sender stopped: lost after the timeout
    assert "receiving 1280x720 video" in stderr and "was lost" in stderr
    assert "Traceback" not in stderr
    assert len(records) >= 90, stderr  # probing skips the first half second or so
    assert all(r["dropped"] == 0 for r in records)
    assert [r["frame"] for r in records] == list(range(len(records)))
    validator = jsonschema.Draft202012Validator(load_schema())
    for record in records:
        validator.validate(record)
    assert _agreement(records, file_records) >= 0.95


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
    assert "never started" in result.stderr and "retrying in 0.5 s" in result.stderr
    assert "Traceback" not in result.stderr
    assert time.monotonic() - started < 20


def test_garbage_datagrams_exit_4_with_one_clear_line() -> None:
    port = free_udp_port()
    process = _start_aerovis(f"udp://127.0.0.1:{port}", "--timeout", "2")
    noise = np.random.default_rng(3)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        deadline = time.monotonic() + 4
        while time.monotonic() < deadline and process.poll() is None:
            sock.sendto(noise.integers(0, 256, 1316, dtype=np.uint8).tobytes(),
                        ("127.0.0.1", port))
            time.sleep(0.002)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 4, stderr
    assert stdout == ""
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1].startswith("aerovis: error: ")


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
    process = _start_aerovis(f"udp://127.0.0.1:{port}", "--timeout", "1.5", "--reconnect", "3",
                             "--live", "every", "--format", "mpegts")
    first = _send_later(f"udp://127.0.0.1:{port}", delay=0.7, stream_format="mpegts", count=60)
    first.join(timeout=30)
    time.sleep(2.5)  # silence: aerovis loses the stream and listens again
    second = _send_later(f"udp://127.0.0.1:{port}", delay=0.0, stream_format="mpegts", count=60)
    stdout, stderr = process.communicate(timeout=90)
    second.join(timeout=30)
    assert process.returncode == 4, stderr
    assert "retrying in" in stderr and "back: receiving 1280x720 video" in stderr
    records = [json.loads(line) for line in stdout.splitlines()]
    assert len(records) > 40


def test_max_frames_ends_a_live_run_normally() -> None:
    port = free_udp_port()
    code, records, stderr = _run_stream(port, "--live", "every", "--max-frames", "5",
                                        "--start", "3", "--stride", "2",
                                        stream_format="mpegts")
    assert code == 0, stderr
    assert len(records) == 5
    frames = [r["frame"] for r in records]
    assert frames[0] >= 3 and all(b - a == 2 for a, b in itertools.pairwise(frames))
