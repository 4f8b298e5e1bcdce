"""Serve a video over TCP the way the AR.Drone 2.0 serves its front camera on port 5555:
H.264 frames, each in a PaVE header (`--framing pave`), or a raw H.264/H.265 byte stream.
For trying `aerovis detect tcp://...` and for the tests and the latency benchmark.

    python samples/tcp_serve.py samples/red-obstacle.mp4 --port 5555 --framing pave

Frames are encoded like the drone's (libx264 baseline-style: no B-frames, zerolatency, an
IDR with SPS and PPS every `--keyframe-every` frames), paced at `--fps`, and sent to each
client that connects, one after the other. With `--mark` each frame carries its number as
blocks in its top-left corner (see udp_send.py).
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import threading
import time
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from udp_send import draw_mark, read_frames

PAVE_SIGNATURE = b"PaVE"
_ENCODERS = {"h264": "libx264", "h265": "libx265"}


def encode(frames: list[np.ndarray], codec: str = "h264", fps: int = 30,
           keyframe_every: int = 30, count: int | None = None,
           mark: bool = False) -> Iterator[tuple[bytes, bool]]:
    """(access unit in Annex B, is keyframe) per frame, frames cycled up to `count`."""
    height, width = frames[0].shape[:2]
    encoder = av.CodecContext.create(_ENCODERS[codec], "w")
    encoder.width, encoder.height, encoder.pix_fmt = width, height, "yuv420p"
    encoder.time_base = Fraction(1, fps)
    encoder.framerate = Fraction(fps)
    if codec == "h264":
        encoder.options = {"preset": "ultrafast", "tune": "zerolatency", "bframes": "0",
                           "g": str(keyframe_every),
                           "x264-params": "scenecut=0:repeat-headers=1"}
    else:
        encoder.options = {"preset": "ultrafast", "tune": "zerolatency",
                           "x265-params": f"keyint={keyframe_every}:min-keyint="
                           f"{keyframe_every}:scenecut=0:bframes=0:repeat-headers=1:"
                           "log-level=error"}
    total = len(frames) if count is None else count
    for number in range(total):
        picture = frames[number % len(frames)].copy()
        if mark:
            draw_mark(picture, number)
        frame = av.VideoFrame.from_ndarray(picture, format="bgr24")
        frame.pts = number
        for packet in encoder.encode(frame):
            yield bytes(packet), packet.is_keyframe
    for packet in encoder.encode(None):
        yield bytes(packet), packet.is_keyframe


def pave_header(payload_size: int, frame_number: int, timestamp_ms: int, width: int,
                height: int, keyframe: bool, header_size: int = 64) -> bytes:
    """The drone's 64-byte (or 68-byte) little-endian header in front of one frame."""
    import struct

    fields = struct.pack("<4sBBHIHHHHIIBBBB", PAVE_SIGNATURE, 2, 4, header_size, payload_size,
                         width, height + (-height % 16), width, height, frame_number,
                         timestamp_ms & 0xFFFFFFFF, 1, 0, 1 if keyframe else 3, 0)
    return fields + bytes(header_size - len(fields))


class Server:
    """Listens on 127.0.0.1 (`port` 0: any free port) and streams to each client in turn:
    `clients` of them, then it stops. `sent` holds (frame number, time.time()) per frame
    handed to the socket."""

    def __init__(self, frames: list[np.ndarray], port: int = 0, framing: str = "pave",
                 codec: str = "h264", fps: int = 30, count: int | None = None,
                 clients: int = 1, mark: bool = False, header_size: int = 64,
                 first_timestamp_ms: int = 1_792_570_814, host: str = "127.0.0.1") -> None:
        self.frames, self.framing, self.codec, self.fps = frames, framing, codec, fps
        self.count, self.clients, self.mark = count, clients, mark
        self.header_size, self.first_timestamp_ms = header_size, first_timestamp_ms
        self.sent: list[tuple[int, float]] = []
        self._units: list[tuple[bytes, bool]] = []
        self._listener = socket.create_server((host, port))
        self.port = self._listener.getsockname()[1]
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def start(self) -> Server:
        """Encode the stream, then listen: a client gets its first frame at once, however
        long the encoder takes to start (libx265 takes a second or more on a loaded core)."""
        self._units = list(encode(self.frames, self.codec, self.fps, count=self.count,
                                  mark=self.mark))
        self._thread.start()
        return self

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    def close(self) -> None:
        self._listener.close()

    def _serve(self) -> None:
        try:
            for _ in range(self.clients):
                connection, _ = self._listener.accept()
                with connection:
                    connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    self._stream(connection)
        except OSError:
            pass  # the client went away, or the listener was closed
        finally:
            self._listener.close()

    def _stream(self, connection: socket.socket) -> None:
        height, width = self.frames[0].shape[:2]
        started = time.perf_counter()
        for number, (unit, keyframe) in enumerate(self._units):
            pause = started + number / self.fps - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
            if self.framing == "pave":
                stamp = self.first_timestamp_ms + round(1000 * number / self.fps)
                unit = pave_header(len(unit), number, stamp, width, height, keyframe,
                                   self.header_size) + unit
            connection.sendall(unit)
            self.sent.append((number, time.time()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("video", type=Path)
    parser.add_argument("--port", type=int, default=5555)
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument("--framing", choices=("pave", "raw"), default="pave")
    parser.add_argument("--codec", choices=("h264", "h265"), default="h264")
    parser.add_argument("--fps", type=int, default=30)
    parser.add_argument("--frames", type=int, default=None, help="default: the video once")
    parser.add_argument("--clients", type=int, default=1, help="clients served in turn")
    parser.add_argument("--mark", action="store_true", help="draw frame numbers")
    parser.add_argument("--log", type=Path, default=None,
                        help="write [frame number, time sent] of every frame here (JSON)")
    args = parser.parse_args(argv)
    server = Server(read_frames(args.video), args.port, args.framing, args.codec, args.fps,
                    args.frames, args.clients, args.mark, host=args.host)
    print(f"serving {args.video} on tcp://{args.host}:{server.port} ({args.framing})",
          flush=True)
    server.start().join()
    if args.log is not None:
        args.log.write_text(json.dumps(server.sent))
    print(f"sent {len(server.sent)} frames")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
