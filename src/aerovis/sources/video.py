"""Video files through OpenCV's FFmpeg backend, frame by frame (memory stays flat)."""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterator
from pathlib import Path

import cv2

from aerovis.errors import InputError
from aerovis.frame import Frame
from aerovis.sources.base import FrameSelection
from aerovis.sources.names import check_utf8_name

#: A container's frame count may be estimated from its duration; allow this much slack
#: before calling a short read a truncation.
_COUNT_SLACK = 0.02
#: ... and a last frame this close to the container's end is the end (its own duration, and
#: a stream that starts a little after the container).
_END_SLACK_S = 0.25


VIDEO_SUFFIXES = frozenset(
    {".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi", ".ts", ".mts", ".m2ts", ".mpg", ".mpeg",
     ".flv", ".wmv", ".h264", ".264", ".h265", ".hevc", ".ogv", ".3gp", ".gif"}
)


def is_video_path(path: Path) -> bool:
    """Whether the file name says it is a video (used to sort glob matches)."""
    return path.suffix.lower() in VIDEO_SUFFIXES


#: FFmpeg's decoder threads. aerovis decodes on its stage workers (or a reader thread) beside
#: the stages; one decoder thread there beats FFmpeg's frame threading, which fights the stages
#: for the same cores (benchmarks/detect_throughput.py: about 390 against 290 frames/s on 2
#: cores).
DECODER_THREADS = 1


def open_video(path: Path, name: str, decoder_threads: int | None = None) -> cv2.VideoCapture:
    """`path` through OpenCV's FFmpeg backend with `decoder_threads` (None: DECODER_THREADS);
    a file FFmpeg cannot open is an `InputError`."""
    threads = DECODER_THREADS if decoder_threads is None else decoder_threads
    check_utf8_name(path)
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG, [cv2.CAP_PROP_N_THREADS, threads])
    if not capture.isOpened():
        capture.release()
        streams = stream_kinds(path)
        if streams is not None and "video" not in streams:
            held = (f"only {' and '.join(sorted(set(streams)))}" if streams
                    else "no streams at all")
            raise InputError(f"{name}: has no video stream (it holds {held})",
                             "give the recording with the camera's video in it")
        raise InputError(
            f"{name}: cannot be opened as a video (not a video, or cut off before its index)",
            "check that it is a complete video file FFmpeg can read (mp4, mkv, avi, ts, ...)",
        )
    return capture


def stream_kinds(path: Path) -> list[str] | None:
    """The kinds of the container's streams (`video`, `audio`, ...), or None when FFmpeg
    cannot open it as a container: what to say of a file OpenCV would not open."""
    import av  # here: only a file that failed to open needs it

    try:
        with av.open(str(path)) as container:
            return [stream.type for stream in container.streams]
    except (av.FFmpegError, OSError, UnicodeError):
        return None


def container_duration_s(path: Path) -> float | None:
    """The video stream's duration (the container's when the stream gives none) in seconds,
    as FFmpeg reads it from the index or the timestamps; None when unknown or unreadable.
    Asked only after a short read: opening the container costs a few milliseconds."""
    import av  # here: a complete read never needs it

    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            if stream.duration is not None and stream.time_base is not None:
                return float(stream.duration * stream.time_base)
            if container.duration is not None:
                return container.duration / 1_000_000
    except (av.FFmpegError, IndexError, OSError, UnicodeError):
        return None
    return None


class VideoSource:
    """Frames of one video file; `t` comes from the container's timestamps.

    `decoder_threads`: FFmpeg's threads for this file (None: `DECODER_THREADS`); a one-core
    batch worker asks for 1 whatever the default."""

    def __init__(self, path: Path, selection: FrameSelection, name: str | None = None,
                 decoder_threads: int | None = None) -> None:
        self.path = path
        self.decoder_threads = decoder_threads
        self.name = name or str(path)
        self.selection = selection
        self._last_t: float | None = None
        probe = open_video(path, self.name)
        self.frame_count = max(int(probe.get(cv2.CAP_PROP_FRAME_COUNT)), 0)
        probe.release()

    def expected_frames(self) -> int | None:
        return self.selection.count(self.frame_count) if self.frame_count else None

    def __iter__(self) -> Iterator[Frame]:
        capture = open_video(self.path, self.name, self.decoder_threads)
        try:
            index, emitted = yield from self._read(capture, 0)
        finally:
            capture.release()
        self._check_complete(index, emitted)

    def _read(self, capture: cv2.VideoCapture, index: int,
              after: Callable[[Frame], None] | None = None,
              ) -> Generator[Frame, None, tuple[int, int]]:
        """The frames the selection wants, reading on from frame `index` (where `capture`
        stands); `after` sees each frame once the consumer is done with it, the capture still
        just past it. Returns (the index after the last frame read, the frames given)."""
        selection = self.selection
        emitted = 0
        while not selection.done(emitted):
            if not selection.wants(index):
                if not capture.grab():
                    break
                # where the read stands, for the truncation check (a frame skipped counts)
                self._last_t = capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
                index += 1
                continue
            ok, image = capture.read()
            if not ok:
                break
            seconds = capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            self._last_t = seconds
            frame = Frame(source=self.name, index=index, t=seconds, image=image)
            yield frame
            emitted += 1
            index += 1
            if after is not None:
                after(frame)
        return index, emitted

    def _check_complete(self, index: int, emitted: int) -> None:
        """A read that stopped short of the selection well before the container's frame
        count is a truncated or corrupt file: one line, after the frames before it."""
        if not self.selection.done(emitted) and self._looks_truncated(index):
            raise InputError(
                f"{self.name}: the video ended after {index} of its {self.frame_count} frames "
                "(truncated or corrupt)",
                "the frames before the break were processed; re-copy or re-encode the file",
            )

    def _looks_truncated(self, frames_read: int) -> bool:
        """A read that stopped well short of the container's frame count, before the end of
        its duration. The count alone overstates many complete files: an MP4 cut without
        re-encoding keeps the frames its edit list hides in its count, a TS or MKV with gaps
        in its timestamps (frames dropped on the radio link, a variable rate) gets a count
        guessed from duration x rate; their last frame still comes at the end."""
        if not self.frame_count or frames_read >= self.frame_count * (1 - _COUNT_SLACK) - 1:
            return False
        duration = container_duration_s(self.path)
        reached = self._time_reached()
        if duration is None or reached is None:
            return True
        return reached < duration * (1 - _COUNT_SLACK) - _END_SLACK_S

    def _time_reached(self) -> float | None:
        """Where in the video the read stopped (the last frame's time), if any was read."""
        return self._last_t
