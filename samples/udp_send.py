"""Stream a video over UDP the way a drone or a ground-station relay does, for trying
`aerovis detect udp://...` and for the tests and the latency benchmark.

    python samples/udp_send.py samples/red-obstacle.mp4 udp://127.0.0.1:5000 [--format h264]

Frames are re-encoded with libx264 (ultrafast, zerolatency, no B-frames, a keyframe every
second or every `--keyframe-every` frames, none at scene cuts) and paced at `--fps`. With
`--mark`, each frame carries its number as a row of black and white blocks in its top-left
corner, so a receiver can tell which frame it got.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np

MARK_BITS = 16
MARK_BLOCK_PX = 16


def read_frames(path: Path) -> list[np.ndarray]:
    """Every frame of a video file, decoded once so that sending is not slowed by decoding."""
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            return frames
        frames.append(image)


def draw_mark(image: np.ndarray, number: int) -> None:
    """Write `number` into the image as MARK_BITS blocks, least significant bit first."""
    for bit in range(MARK_BITS):
        value = 255 if (number >> bit) & 1 else 0
        image[:MARK_BLOCK_PX, bit * MARK_BLOCK_PX:(bit + 1) * MARK_BLOCK_PX] = value


def read_mark(image: np.ndarray) -> int:
    """The number `draw_mark` wrote (the block centres survive compression)."""
    inset = MARK_BLOCK_PX // 4
    number = 0
    for bit in range(MARK_BITS):
        block = image[inset:MARK_BLOCK_PX - inset,
                      bit * MARK_BLOCK_PX + inset:(bit + 1) * MARK_BLOCK_PX - inset]
        number |= int(block.mean() > 127) << bit
    return number


def _open_output(url: str, stream_format: str, fps: int, size: tuple[int, int],
                 keyframe_every: int, bframes: int = 0):
    muxer_options = {"flush_packets": "1", "max_delay": "0"} if stream_format == "mpegts" else {}
    packet = 1316 if stream_format == "mpegts" else 1400
    container = av.open(f"{url}?pkt_size={packet}", mode="w", format=stream_format,
                        options=muxer_options)
    # keyframes exactly every `keyframe_every` frames, none at scene cuts; B-frames need the
    # encoder to look ahead, which zerolatency turns off
    params = "scenecut=0" + (f":bframes={bframes}:rc-lookahead={bframes}" if bframes else "")
    options = {"preset": "ultrafast", "g": str(keyframe_every), "repeat-headers": "1",
               "x264-params": params}
    if not bframes:
        options.update(tune="zerolatency", bframes="0")
    stream = container.add_stream("libx264", rate=fps, options=options)
    stream.width, stream.height, stream.pix_fmt = size[0], size[1], "yuv420p"
    return container, stream


def send(
    frames: list[np.ndarray], url: str, stream_format: str = "mpegts", fps: int = 30,
    count: int | None = None, mark: bool = False, resize_at: int | None = None,
    keyframe_every: int | None = None, bframes: int = 0,
) -> list[tuple[int, float]]:
    """Send `count` frames (cycling through `frames`) in real time; (number, time.time()) of
    each frame once it was handed to the socket. From `resize_at` on, frames are sent at half
    size through a new encoder, as a sender that changes resolution does. `keyframe_every`
    is the keyframe interval in frames (default: one a second); `bframes` B-frames between
    references (a camera's encoder that reorders frames: the receiver's decoder holds that
    many pictures until the next reference, or the end)."""
    count = len(frames) if count is None else count
    keyframe_every = keyframe_every or fps
    height, width = frames[0].shape[:2]
    container, stream = _open_output(url, stream_format, fps, (width, height), keyframe_every,
                                     bframes)
    sent: list[tuple[int, float]] = []
    started = time.perf_counter()
    try:
        for number, image in zip(range(count), _cycle(frames), strict=False):
            if resize_at is not None and number == resize_at:
                _flush(container, stream)
                container.close()
                width, height = width // 2, height // 2
                container, stream = _open_output(url, stream_format, fps, (width, height),
                                                 keyframe_every, bframes)
            picture = image.copy() if (width, height) == image.shape[1::-1] else \
                cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
            if mark:
                draw_mark(picture, number)
            pause = started + number / fps - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
            frame = av.VideoFrame.from_ndarray(picture, format="bgr24")
            frame.pts, frame.time_base = number, Fraction(1, fps)
            for packet in stream.encode(frame):
                container.mux(packet)
            sent.append((number, time.time()))
        _flush(container, stream)
    finally:
        container.close()
    return sent


def _cycle(frames: list[np.ndarray]) -> Iterator[np.ndarray]:
    while True:
        yield from frames


def _flush(container, stream) -> None:
    for packet in stream.encode(None):
        container.mux(packet)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("video", type=Path)
    parser.add_argument("url", help="udp://HOST:PORT")
    parser.add_argument("--format", choices=("mpegts", "h264"), default="mpegts")
    parser.add_argument("--fps", type=int, default=30)
    parser.add_argument("--frames", type=int, default=None, help="default: the video once")
    parser.add_argument("--mark", action="store_true", help="draw frame numbers")
    parser.add_argument("--keyframe-every", type=int, default=None, metavar="N",
                        help="keyframe interval in frames (default: --fps, one a second)")
    args = parser.parse_args(argv)
    sent = send(read_frames(args.video), args.url, args.format, args.fps, args.frames, args.mark,
                keyframe_every=args.keyframe_every)
    print(f"sent {len(sent)} frames to {args.url} as {args.format}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
