"""`aerovis detect rtsp://...` against a real RTSP server on loopback (gst-rtsp-server, run by
the system python3 from tests/rtsp_server.py): a camera's stream over TCP and UDP against the
same clip read as a file, the password never shown, a server that stops and comes back, a
stream with no video, and each way a server refuses (the server's own reason in one line)."""

from __future__ import annotations

import itertools
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from stream_servers import (
    Listener,
    RtspServer,
    agreement,
    file_records,
    free_tcp_port,
    rtsp_server_missing,
    write_short_clip,
)

needs_server = pytest.mark.skipif(rtsp_server_missing() is not None,
                                  reason=rtsp_server_missing() or "")
PASSWORD = "k9-Hunter2-zq"  # distinctive: the tests look for it everywhere


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_short_clip(tmp_path_factory.mktemp("rtsp") / "clip.mp4")


@pytest.fixture(scope="module")
def reference(clip: Path) -> list[dict]:
    return file_records(clip)


@pytest.fixture(scope="module")
def login_server(clip: Path) -> Iterator[RtspServer]:
    """A camera that asks for user `pilot` and PASSWORD, serving the clip at /live."""
    if rtsp_server_missing():
        pytest.skip(rtsp_server_missing() or "")
    with RtspServer(free_tcp_port(), "--clip", str(clip), "--user", "pilot",
                    "--password", PASSWORD) as server:
        yield server


@needs_server
@pytest.mark.parametrize("transport", ["tcp", "udp"])
def test_a_camera_stream_gives_the_file_records_and_never_shows_the_password(
    transport: str, login_server: RtspServer, reference: list[dict],
) -> None:
    url = f"rtsp://pilot:{PASSWORD}@127.0.0.1:{login_server.port}/live"
    listener = Listener(url, "--live", "every", "--rtsp-transport", transport, "--timeout", "3")
    code, records, stderr = listener.finish()
    assert code == 4, stderr  # the clip ended: the server said so
    assert "Traceback" not in stderr
    assert "receiving 1280x720 video" in stderr
    if transport == "tcp":  # over UDP the end (an RTCP BYE) may be lost: then it goes quiet
        assert "the sender ended the stream" in stderr
    shown = f"rtsp://pilot:***@127.0.0.1:{login_server.port}/live"
    assert all(r["source"] == shown for r in records)
    assert shown in stderr
    assert PASSWORD not in stderr and PASSWORD not in "".join(map(str, records))
    assert [r["frame"] for r in records] == list(range(len(records)))
    assert agreement(records, reference) >= 0.95, stderr
    # RTP carries the sender's clock: 1/30 s apart (the first packet comes without a time)
    times = [r["t"] for r in records[1:]]
    assert all(abs(b - a - 1 / 30) < 0.005 for a, b in itertools.pairwise(times))


@needs_server
def test_a_server_that_stops_and_comes_back_is_reconnected(clip: Path) -> None:
    port = free_tcp_port()
    server = RtspServer(port, "--clip", str(clip))
    listener = Listener(f"rtsp://127.0.0.1:{port}/live", "--live", "every", "--timeout", "2",
                        "--reconnect", "4", "--max-frames", "100")
    try:
        listener.wait_for("receiving 1280x720 video")
        time.sleep(0.7)
        server.stop()  # the camera reboots
        listener.wait_for("retrying in")
        server = RtspServer(port, "--clip", str(clip))
        code, records, stderr = listener.finish()
    finally:
        listener.kill()
        server.stop()
    assert code == 0, stderr
    assert "back: receiving 1280x720 video" in stderr and "Traceback" not in stderr
    assert len(records) == 100
    assert [r["frame"] for r in records] == list(range(100))


@needs_server
def test_a_stream_without_video_is_named_as_such(cli) -> None:
    port = free_tcp_port()
    with RtspServer(port, "--audio-only"):
        result = cli("detect", f"rtsp://127.0.0.1:{port}/live", "--timeout", "3", "-q")
    assert result.code == 4, result.stderr
    assert result.stdout == ""
    assert result.stderr.splitlines() == [
        f"aerovis: error: rtsp://127.0.0.1:{port}/live: the stream carries no video track; "
        "check what the sender sends"]


@needs_server
@pytest.mark.parametrize(("login", "path", "message"), [
    ("", "/live", "the server asks for a login (401 Unauthorized); put them in the URL"),
    ("pilot:Wrong-Pass-77@", "/live",
     "the server refused the user name and password (401 Unauthorized)"),
    (f"pilot:{PASSWORD}@", "/no/such/path",
     "the server has no stream at /no/such/path (404 Not Found)"),
], ids=["401-no-login", "401-wrong-password", "404-path-that-does-not-exist"])
def test_a_refusal_is_one_line_with_the_servers_reason(
    login: str, path: str, message: str, login_server: RtspServer, cli,
) -> None:
    started = time.monotonic()
    result = cli("detect", f"rtsp://{login}127.0.0.1:{login_server.port}{path}", "-q",
                 "--reconnect", "3")
    assert result.code == 4, result.stderr
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("aerovis: error: "), result.stderr
    assert message in lines[0]
    assert time.monotonic() - started < 30, "a refusal is final: no retries"
    for secret in (PASSWORD, "Wrong-Pass-77"):
        assert secret not in result.stderr


class _FakeServer:
    """A TCP server that answers every request with one fixed reply: an RTSP server with a
    status of its own, or a web server on the port an RTSP URL names."""

    def __init__(self, reply: str) -> None:
        self._socket = socket.socket()
        self._socket.bind(("127.0.0.1", 0))
        self._socket.listen(4)
        self._socket.settimeout(0.2)
        self.port = self._socket.getsockname()[1]
        self._reply = reply
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                connection, _ = self._socket.accept()
            except TimeoutError:
                continue
            with connection:
                connection.settimeout(5)
                request = b""
                while b"\r\n\r\n" not in request:
                    chunk = connection.recv(4096)
                    if not chunk:
                        break
                    request += chunk
                cseq = next((line.split(b":", 1)[1].strip() for line in request.split(b"\r\n")
                             if line.lower().startswith(b"cseq:")), b"1")
                connection.sendall(self._reply.replace("{cseq}", cseq.decode()).encode())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self._socket.close()


@pytest.mark.parametrize(("status", "message"), [
    ("404 Stream Not Configured", "the server has no stream at /cam (404 Stream Not Configured)"),
    ("403 Forbidden By Policy", "the server refused OPTIONS (403 Forbidden By Policy)"),
])
def test_a_status_the_server_sends_is_reported_with_its_reason(
    status: str, message: str, cli,
) -> None:
    server = _FakeServer(f"RTSP/1.0 {status}\r\nCSeq: {{cseq}}\r\n\r\n")
    try:
        result = cli("detect", f"rtsp://127.0.0.1:{server.port}/cam", "-q")
    finally:
        server.close()
    assert result.code == 4
    assert result.stderr.splitlines() == [
        f"aerovis: error: rtsp://127.0.0.1:{server.port}/cam: {message}; check "
        + ("the path: the camera's manual or app names it" if "404" in status else
           "the URL and the camera's stream settings")]


def test_a_web_server_on_the_port_is_not_taken_for_a_camera(cli) -> None:
    server = _FakeServer("HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello")
    try:
        result = cli("detect", f"rtsp://127.0.0.1:{server.port}/cam", "-q")
    finally:
        server.close()
    assert result.code == 4
    assert "does not answer as an RTSP server" in result.stderr
    assert len(result.stderr.splitlines()) == 1


def test_a_server_nobody_runs_is_exit_4_in_bounded_time(cli) -> None:
    port = free_tcp_port()
    started = time.monotonic()
    result = cli("detect", f"rtsp://pilot:{PASSWORD}@127.0.0.1:{port}/live", "--reconnect", "2",
                 "--timeout", "5")
    assert result.code == 4, result.stderr
    assert time.monotonic() - started < 30  # refused at once; two retries, 0.5 s and 1 s apart
    assert "Traceback" not in result.stderr and PASSWORD not in result.stderr
    lines = result.stderr.splitlines()
    assert sum("connection refused" in line and "retrying in" in line for line in lines) == 2
    assert lines[-1].startswith(f"aerovis: error: rtsp://pilot:***@127.0.0.1:{port}/live: "
                                f"connection refused at 127.0.0.1:{port}")


def test_a_malformed_url_is_refused_without_showing_its_password(cli) -> None:
    result = cli("detect", f"rtsp://pilot:{PASSWORD}@127.0.0.1:99999/live")
    assert result.code == 2
    assert result.stderr.splitlines() == [
        "aerovis: error: malformed RTSP URL 'rtsp://pilot:***@127.0.0.1:99999/live': the "
        "port is not a number in 1..65535; write rtsp://HOST[:PORT]/PATH, with "
        "USER:PASSWORD@ before HOST if the camera asks"]


@pytest.mark.parametrize(("url", "shown"), [
    ("rtsp://admin:pa55@10.0.0.7:554/stream1", "rtsp://admin:***@10.0.0.7:554/stream1"),
    ("rtsp://admin@10.0.0.7/live", "rtsp://admin@10.0.0.7/live"),  # no password to hide
    ("rtsp://:only-pass@cam/live", "rtsp://:***@cam/live"),
    ("rtsp://cam/live?user=a&password=xyz&channel=1",
     "rtsp://cam/live?user=a&password=***&channel=1"),
    ("rtsp://cam/live?token=abc", "rtsp://cam/live?token=***"),
    ("rtsp://cam/live", "rtsp://cam/live"),
])
def test_credentials_are_masked_in_the_name(url: str, shown: str) -> None:
    from aerovis.sources.rtsp import RtspSource

    assert RtspSource(url).name == shown


def test_a_server_that_accepts_but_never_answers_is_exit_4_after_the_timeout(cli) -> None:
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(4)  # connections are accepted by the kernel, and never answered
        port = silent.getsockname()[1]
        started = time.monotonic()
        result = cli("detect", f"rtsp://127.0.0.1:{port}/live", "--timeout", "1", "-q")
    assert result.code == 4
    assert time.monotonic() - started < 15
    assert result.stderr.splitlines() == [
        f"aerovis: error: rtsp://127.0.0.1:{port}/live: the server at 127.0.0.1:{port} "
        "accepted the connection but did not answer in 1 s; check the port and that the "
        "camera's RTSP server runs; --timeout S waits longer, --reconnect N keeps trying"]
