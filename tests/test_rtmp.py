"""`aerovis detect rtmp://@:PORT/APP/KEY` as the server a real publisher pushes to (the
ffmpeg program, `-f flv`, as a DJI app's custom RTMP stream does): the records against the
same clip read as a file, the key never shown, a publisher that stops and comes back, a
stream with no video, the wrong key or application, and a port already in use."""

from __future__ import annotations

import random
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from stream_servers import (
    Listener,
    agreement,
    ffmpeg_missing,
    file_records,
    free_tcp_port,
    publish,
    publish_later,
    write_short_clip,
)

needs_ffmpeg = pytest.mark.skipif(ffmpeg_missing() is not None, reason=ffmpeg_missing() or "")
KEY = "drone-7Qx9-key"  # distinctive: the tests look for it everywhere


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_short_clip(tmp_path_factory.mktemp("rtmp") / "clip.mp4")


@pytest.fixture(scope="module")
def reference(clip: Path) -> list[dict]:
    return file_records(clip)


def _listen(port: int, *args: str, key: str = KEY) -> Listener:
    """aerovis listening on `port`; with -q no status line says so, and `publish` tries
    again until the port is open."""
    listener = Listener(f"rtmp://127.0.0.1:{port}/live/{key}", *args)
    if "-q" not in args:
        listener.wait_for("waiting for rtmp://")
    return listener


@needs_ffmpeg
def test_a_published_stream_gives_the_file_records_and_never_shows_the_key(
    clip: Path, reference: list[dict],
) -> None:
    port = free_tcp_port()
    listener = _listen(port, "--live", "every", "--timeout", "20")
    sent = publish(f"rtmp://127.0.0.1:{port}/live/{KEY}", "-i", str(clip), "-c", "copy")
    code, records, stderr = listener.finish()
    assert sent.returncode == 0, sent.stderr
    assert code == 4, stderr  # the publisher ended its stream
    assert "the sender ended the stream" in stderr and "Traceback" not in stderr
    shown = f"rtmp://127.0.0.1:{port}/live/***"
    assert all(r["source"] == shown for r in records) and shown in stderr
    assert KEY not in stderr and KEY not in "".join(map(str, records))
    assert [r["frame"] for r in records] == list(range(len(records)))
    assert agreement(records, reference) >= 0.95, stderr
    # FLV carries the publisher's clock, in milliseconds
    assert [r["t"] for r in records[:3]] == [0.0, 0.033, 0.067]


@needs_ffmpeg
def test_a_publisher_that_stops_and_comes_back_is_received_again(clip: Path) -> None:
    port = free_tcp_port()
    listener = _listen(port, "--live", "every", "--timeout", "20", "--reconnect", "2",
                       "--max-frames", "120")
    try:
        url = f"rtmp://127.0.0.1:{port}/live/{KEY}"
        first = publish(url, "-i", str(clip), "-c", "copy")
        listener.wait_for("reconnecting to rtmp://")
        second = publish(url, "-i", str(clip), "-c", "copy")
        code, records, stderr = listener.finish()
    finally:
        listener.kill()
    assert first.returncode == 0, first.stderr
    assert code == 0, stderr  # --max-frames reached during the second stream
    assert "back: receiving 1280x720 video" in stderr
    assert len(records) == 120 and [r["frame"] for r in records] == list(range(120))
    assert second.returncode != 0, "aerovis closed the connection after its last frame"


@needs_ffmpeg
def test_a_stream_without_video_is_named_as_such() -> None:
    port = free_tcp_port()
    listener = _listen(port, "--timeout", "20")
    publisher, _ = publish_later(f"rtmp://127.0.0.1:{port}/live/{KEY}", "-f", "lavfi", "-i",
                                 "sine=duration=3", "-c:a", "aac")
    code, records, stderr = listener.finish()
    publisher.join(timeout=30)
    assert code == 4 and records == []
    assert stderr.strip().splitlines()[-1] == (
        f"aerovis: error: rtmp://127.0.0.1:{port}/live/***: the stream carries no video "
        "track; check what the sender sends")


@needs_ffmpeg
@pytest.mark.parametrize(("path", "message"), [
    ("live/Wrong-Key-31", "a publisher sent the wrong stream key and was refused; set the "
                          "same key in the publisher's RTMP URL as in aerovis's"),
    (f"other/{KEY}", "a publisher asked for application 'other', not 'live', and was refused"),
], ids=["wrong-key", "wrong-application"])
def test_a_publisher_with_the_wrong_key_or_application_is_refused(
    path: str, message: str, clip: Path,
) -> None:
    port = free_tcp_port()
    listener = _listen(port, "--timeout", "20", "-q")
    sent = publish(f"rtmp://127.0.0.1:{port}/{path}", "-i", str(clip), "-c", "copy")
    code, records, stderr = listener.finish()
    assert code == 4 and records == []
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"aerovis: error: rtmp://127.0.0.1:{port}/live/***: {message}"), stderr
    assert KEY not in stderr and "Wrong-Key-31" not in stderr
    assert sent.returncode != 0, "the publisher's connection was closed"


@needs_ffmpeg
def test_without_a_key_in_the_url_any_key_is_accepted(clip: Path) -> None:
    port = free_tcp_port()
    listener = Listener(f"rtmp://@:{port}/live", "--live", "every", "--timeout", "20",
                        "--max-frames", "30")
    listener.wait_for("waiting for rtmp://")
    publisher, _ = publish_later(f"rtmp://127.0.0.1:{port}/live/anything", "-i", str(clip),
                                 "-c", "copy")
    code, records, stderr = listener.finish()
    publisher.join(timeout=30)
    assert code == 0, stderr
    assert len(records) == 30 and records[0]["source"] == f"rtmp://@:{port}/live"


def test_no_publisher_is_exit_4_after_the_timeout(cli) -> None:
    port = free_tcp_port()
    started = time.monotonic()
    result = cli("detect", f"rtmp://@:{port}/live/{KEY}", "--timeout", "1", "-q")
    assert result.code == 4
    assert time.monotonic() - started < 20
    assert result.stderr.splitlines() == [
        f"aerovis: error: rtmp://@:{port}/live/***: the stream never started (no video for "
        "1 s); no publisher connected: check the RTMP URL in the drone's app (this machine's "
        "address, the port, APP/KEY); --timeout S waits longer"]
    assert KEY not in result.stderr


def test_a_connection_that_is_not_rtmp_is_refused_in_one_line(cli) -> None:
    """Something connects and sends bytes that are no RTMP handshake (a port scanner, a
    client of another protocol): the attempt fails, named as such, and the run ends."""
    port = free_tcp_port()
    stop = threading.Event()

    def pester() -> None:
        noise = random.Random(5)
        while not stop.is_set():
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1) as connection:
                    connection.sendall(bytes(noise.randrange(256) for _ in range(600)))
                    time.sleep(0.3)
            except OSError:
                time.sleep(0.1)  # not listening yet

    thread = threading.Thread(target=pester, daemon=True)
    thread.start()
    try:
        result = cli("detect", f"rtmp://127.0.0.1:{port}/live/{KEY}", "--timeout", "10", "-q")
    finally:
        stop.set()
        thread.join(timeout=5)
    assert result.code == 4
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"aerovis: error: rtmp://127.0.0.1:{port}/live/***: a publisher connected but its "
        "stream could not be read"), result.stderr


@pytest.fixture
def busy_tcp_port() -> Iterator[int]:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen(1)
        yield holder.getsockname()[1]


def test_a_port_in_use_is_exit_3(cli, busy_tcp_port: int) -> None:
    result = cli("detect", f"rtmp://127.0.0.1:{busy_tcp_port}/live/{KEY}")
    assert result.code == 3
    assert result.stderr.splitlines() == [
        f"aerovis: error: cannot listen on TCP port {busy_tcp_port}: Address already in use; "
        "stop the program using it or pick another port"]
