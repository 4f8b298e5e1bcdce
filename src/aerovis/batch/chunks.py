"""Long videos in pieces: plan the frame ranges, and read one range after a seek.

A video's selected frames (`--start`, `--stride`, `--max-frames`) are cut into pieces of K
selected frames; piece j reads its own range with the same frame selection shifted to its
first frame, so the pieces' records, joined in order, are the sequential run's records.

OpenCV's FFmpeg reader seeks (`CAP_PROP_POS_FRAMES`) to the keyframe before the frame asked
for and decodes forward to it, so the frames decoded from there are those of a decode from
the start. That holds for constant-rate files whose timestamps map to frame numbers; to catch
a file where it does not, each piece also decodes the frame just before its range (the
previous piece's last frame) and both report a digest of that frame's pixels and its time.
The driver joins pieces only where the digests agree, and otherwise redoes the video in one
piece.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from aerovis.frame import Frame
from aerovis.sources.base import FrameSelection
from aerovis.sources.video import VideoSource, open_video

#: What identifies a decoded frame for the boundary check: pixel digest and time (ms).
FrameMark = tuple[str, float]

#: The head of a piece whose range could not be reached: no frame's mark.
UNREACHABLE: FrameMark = ("unreachable", -1.0)

#: `--chunk-frames auto` cuts no piece shorter than this: a piece costs one open and one seek
#: (about 60 ms of CPU on a 1280x720 H.264 file with a keyframe every 60 frames, some 8
#: frames of `red-obstacle`'s work; benchmarks/batch.py), under 3 % of 300 frames.
MIN_AUTO_PIECE_FRAMES = 300
#: ... and aims at this many pieces a core, so that a core slowed by other work (a shared CI
#: machine) holds up the end of the run by half a core's share at most.
AUTO_PIECES_PER_CORE = 2


def auto_chunk_frames(selected_frames: list[int], cores: int) -> int:
    """`--chunk-frames auto`: the piece length that cuts all the videos' selected frames
    together into about `AUTO_PIECES_PER_CORE` pieces a core, none shorter than
    `MIN_AUTO_PIECE_FRAMES`. Many short inputs are left whole: one task each already keeps
    every core busy."""
    total = sum(selected_frames)
    return max(MIN_AUTO_PIECE_FRAMES, -(-total // max(1, AUTO_PIECES_PER_CORE * cores)))


@dataclass(frozen=True)
class Piece:
    """One range of a split video: source frames [first, end), and its frame selection."""

    index: int
    count: int
    first: int
    end: int | None  # None: to the end of the video
    selection: FrameSelection


def plan_pieces(selection: FrameSelection, frame_count: int, chunk_frames: int) -> list[Piece]:
    """The pieces of a video of `frame_count` frames (as its container says), K selected
    frames each; a video with no more than K selected frames is one piece."""
    selected = selection.count(frame_count)
    if selected <= chunk_frames:
        return [Piece(0, 1, selection.start, None, selection)]
    count = -(-selected // chunk_frames)
    pieces: list[Piece] = []
    for j in range(count):
        first = selection.start + selection.stride * j * chunk_frames
        last_piece = j == count - 1
        end = None if last_piece else first + selection.stride * chunk_frames
        if last_piece:
            # The last piece reads on to the end (a container's count may be an estimate),
            # within what --max-frames leaves.
            left = None if selection.max_frames is None else selected - j * chunk_frames
            wanted = FrameSelection(first, selection.stride, left)
        else:
            wanted = FrameSelection(first, selection.stride, chunk_frames)
        pieces.append(Piece(j, count, first, end, wanted))
    return pieces


def mark(image: np.ndarray, capture: cv2.VideoCapture) -> FrameMark:
    return hashlib.blake2b(image.tobytes(), digest_size=16).hexdigest(), round(
        capture.get(cv2.CAP_PROP_POS_MSEC), 3)


class PieceSource(VideoSource):
    """The frames of one piece of a video, read after a seek to just before its range.

    `head` is the mark of the frame before the range (None for the first piece), `tail` the
    mark of the range's last frame (None for the last piece, or when the video ended
    sooner)."""

    def __init__(self, path: Path, piece: Piece, name: str,
                 decoder_threads: int | None = None) -> None:
        super().__init__(path, piece.selection, name=name, decoder_threads=decoder_threads)
        self.piece = piece
        self.head: FrameMark | None = None
        self.tail: FrameMark | None = None

    def __iter__(self) -> Iterator[Frame]:
        capture = open_video(self.path, self.name, self.decoder_threads)
        piece = self.piece
        index = emitted = 0
        reachable = True

        def mark_tail(frame: Frame) -> None:
            if piece.end is not None and frame.index + 1 == piece.end:
                self.tail = mark(frame.image, capture)

        try:
            if piece.index > 0:  # the first piece decodes from the start, as a plain run does
                capture.set(cv2.CAP_PROP_POS_FRAMES, piece.first - 1)
                ok, image = capture.read()
                index = piece.first
                if ok:
                    self.head = mark(image, capture)
                else:
                    # Past the end, so the container's count overstated the frames (an MP4
                    # cut without re-encoding, a TS with a dropout), or a seek that failed:
                    # either way the pieces do not tile the video, and the driver redoes it
                    # in one piece (UNREACHABLE agrees with no tail), which judges its end.
                    self.head, reachable = UNREACHABLE, False
            if reachable:
                index, emitted = yield from self._read(capture, index, after=mark_tail)
            if piece.end is not None and self.selection.done(emitted) and self.tail is None:
                self._read_tail(capture, index)
        finally:
            capture.release()
        if reachable:
            self._check_complete(index, emitted)

    def _read_tail(self, capture: cv2.VideoCapture, index: int) -> None:
        """Decode on to the range's last frame (skipped by --stride) for the boundary check."""
        assert self.piece.end is not None
        while index < self.piece.end - 1:
            if not capture.grab():
                return
            index += 1
        ok, image = capture.read()
        if ok:
            self.tail = mark(image, capture)
