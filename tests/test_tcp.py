"""Live tcp:// input against a test server on loopback: the AR.Drone 2.0's PaVE frames (64-
and 68-byte headers), raw H.264 and H.265, a server that stops and comes back, and what is
refused: nobody listening, PaVE options on a raw stream and the reverse, the wrong codec."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import threading
import time

import pytest

from aerovis.sources.pave import NotPave, parse_header

from conftest import CLIP, load_sample_script
from live_tools import Aerovis, agreement, file_run

SERVE = load_sample_script("tcp_serve")
FRAMES = SERVE.read_frames(CLIP)
DRONE_CLOCK_MS = 1_792_570_814


@pytest.fixture(scope="module")
def file_records() -> list[dict]:
    return file_run(str(CLIP))


def _receive(server, *args: str) -> tuple[int, list[dict], str]:
    server.start()
    aerovis = Aerovis(f"tcp://127.0.0.1:{server.port}", "--timeout", "2", "--live", "every",
                      *args)
    try:
        return aerovis.finish()
    finally:
        server.close()


@pytest.mark.parametrize("header_size", [64, 68])
def test_pave_frames_as_the_ar_drone_sends_them(header_size: int, file_records) -> None:
    """Every frame becomes a record with the drone's timestamp as `t`, and detections agree
    with the file run of the clip."""
    server = SERVE.Server(FRAMES, framing="pave", count=90, header_size=header_size,
                          first_timestamp_ms=DRONE_CLOCK_MS)
    code, records, stderr = _receive(server, "--framing", "pave")
    assert code == 4, stderr  # the drone stopped sending: a live stream ended
    assert "receiving 1280x720 video" in stderr and "Traceback" not in stderr
    assert "the server closed the connection (the stream ended); --reconnect N" in stderr
    assert len(records) == 90, stderr
    assert records[0]["t"] == DRONE_CLOCK_MS / 1000
    assert records[1]["t"] == round((DRONE_CLOCK_MS + 33) / 1000, 3)
    assert agreement(records, file_records, t0=DRONE_CLOCK_MS / 1000) >= 0.95


@pytest.mark.parametrize("codec", ["h264", "h265"])
def test_a_raw_byte_stream(codec: str, file_records) -> None:
    server = SERVE.Server(FRAMES, framing="raw", codec=codec, count=60)
    code, records, stderr = _receive(server, "--codec", codec)
    assert code == 4, stderr
    assert len(records) >= 58, stderr
    # a raw stream carries no clock: compare in order from the first frame (a TCP stream
    # loses none)
    timed = [dict(r, t=i / 30) for i, r in enumerate(records)]
    assert agreement(timed, file_records) >= 0.95


def test_a_server_that_stops_and_comes_back() -> None:
    server = SERVE.Server(FRAMES, framing="pave", count=45, clients=2)
    code, records, stderr = _receive(server, "--framing", "pave", "--reconnect", "2")
    assert code == 4, stderr
    assert "retrying in" in stderr and "back: receiving 1280x720 video" in stderr
    assert len(records) == 90


def _last_error(*args: str) -> tuple[int, str, str]:
    result = subprocess.run([sys.executable, "-m", "aerovis", "detect", *args],
                            capture_output=True, text=True, timeout=60)
    assert "Traceback" not in result.stderr
    return result.returncode, result.stdout, result.stderr.strip().splitlines()[-1]


def test_a_port_nobody_listens_on() -> None:
    server = SERVE.Server(FRAMES)  # bound, never started, then closed: a free port
    port = server.port
    server.close()
    started = time.monotonic()
    code, stdout, last = _last_error(f"tcp://127.0.0.1:{port}", "--timeout", "1")
    assert code == 4 and stdout == ""
    assert last == (f"aerovis: error: tcp://127.0.0.1:{port}: cannot connect: Connection "
                    f"refused (nothing accepts TCP connections on 127.0.0.1:{port}); check "
                    "the address and that the sender serves video there; --reconnect N "
                    "retries, --timeout S waits longer")
    assert time.monotonic() - started < 30


def test_a_server_that_closes_every_connection_at_once_is_named() -> None:
    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    listener.settimeout(0.2)
    stop = threading.Event()

    def refuse_politely() -> None:  # accept, send nothing, close
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                listener.accept()[0].close()

    thread = threading.Thread(target=refuse_politely, daemon=True)
    thread.start()
    try:
        code, stdout, last = _last_error(f"tcp://127.0.0.1:{port}", "--timeout", "2")
    finally:
        stop.set()
        thread.join(timeout=5)
        listener.close()
    assert code == 4 and stdout == ""
    assert last.startswith(f"aerovis: error: tcp://127.0.0.1:{port}: the server accepted the "
                           "connection and closed it without sending anything; ")


def test_an_unknown_host_cannot_start_the_stream_as_with_rtsp() -> None:
    # A name that does not resolve (mistyped, or the network that resolves it is down) is a
    # stream that cannot start, exit 4, as rtsp:// reports it; --reconnect tries it again.
    code, stdout, last = _last_error("tcp://no-such-host.invalid:5555", "--timeout", "2",
                                     "--reconnect", "1")
    assert code == 4 and stdout == ""
    assert last.startswith("aerovis: error: tcp://no-such-host.invalid:5555: unknown host "
                           "'no-such-host.invalid' (")
    assert last.endswith("); check the address and the network; --reconnect N keeps trying")


def test_framing_pave_on_a_raw_stream() -> None:
    server = SERVE.Server(FRAMES, framing="raw", count=30).start()
    code, stdout, last = _last_error(f"tcp://127.0.0.1:{server.port}", "--framing", "pave",
                                     "--timeout", "3")
    server.close()
    assert code == 4 and stdout == ""
    assert "no PaVE header in the first" in last
    assert "(it looks like a raw H.264/H.265 stream: drop --framing pave)" in last


def test_a_pave_stream_read_as_raw_is_named() -> None:
    server = SERVE.Server(FRAMES, framing="pave", count=30).start()
    code, _, last = _last_error(f"tcp://127.0.0.1:{server.port}", "--timeout", "3")
    server.close()
    assert code == 4
    assert last.endswith("the stream is in PaVE frames (an AR.Drone 2.0); give --framing pave")


def test_codec_h265_for_an_h264_stream() -> None:
    server = SERVE.Server(FRAMES, framing="raw", codec="h264", count=30).start()
    code, _, last = _last_error(f"tcp://127.0.0.1:{server.port}", "--codec", "h265",
                                "--timeout", "3")
    server.close()
    assert code == 4
    assert last.endswith("the stream is H264, not H265; give --codec h264")


def test_pave_header_fields_are_read_from_the_sdk_layout() -> None:
    """The test server's header (written from the SDK's struct, not with aerovis's code)
    parses to the values it was given; a header without the signature is refused."""
    data = SERVE.pave_header(2632, 17368, DRONE_CLOCK_MS, 640, 360, keyframe=False)
    header = parse_header(data)
    assert (header.version, header.codec, header.header_size, header.payload_size) == \
        (2, 4, 64, 2632)
    assert (header.width, header.height, header.frame_number, header.timestamp_ms) == \
        (640, 368, 17368, DRONE_CLOCK_MS)
    assert header.frame_type == 3 and header.has_payload
    with pytest.raises(NotPave):
        parse_header(b"PAVE" + data[4:])


def test_bytes_that_never_make_a_picture_end_at_the_timeout() -> None:
    """A server that streams bytes with no H.264 start code in them (another protocol on
    the port) kept FFmpeg's demuxer reading for as long as they came: --timeout now counts
    from the last picture, so the run ends while the bytes still arrive."""
    import random
    import socket
    import threading

    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    stop = threading.Event()
    noise = bytes(random.Random(5).choice(range(1, 256)) for _ in range(65536))  # no 00 00 01

    def serve() -> None:
        connection, _ = listener.accept()
        with connection:
            while not stop.is_set():
                try:
                    connection.sendall(noise)
                except OSError:
                    return
                time.sleep(0.01)

    threading.Thread(target=serve, daemon=True).start()
    started = time.monotonic()
    try:
        code, stdout, last = _last_error(f"tcp://127.0.0.1:{port}", "--timeout", "2")
    finally:
        stop.set()
        listener.close()
    assert code == 4 and stdout == ""
    assert "data arrives but" in last, last
    assert time.monotonic() - started < 20
