"""Live video sources: a reader thread that decodes while the pipeline works, and the
hand-over policies, shared by every protocol (one module per protocol family in `sources/`).

Decoding goes through PyAV (FFmpeg) on a reader thread of its own, which keeps reading
whatever the pipeline does, so neither FFmpeg's receive buffer nor its decoder fills with old
frames: that backlog is how seed 000 saw 15 s of delay. One decoder thread and FFmpeg's
low-delay flags add no frames of latency. PyAV rather than OpenCV's FFmpeg backend because
aerovis needs the decoder's options (OpenCV passes its options to the demuxer only), the
decoder's errors (to count broken frames), read timeouts and the input format.

Policies: `latest` hands the pipeline the newest frame and counts the ones it skipped;
`every` hands over every frame through a bounded queue. A protocol supplies only how to open
its stream (`LiveSource.open_stream`) and what to tell the user when that fails.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from aerovis.errors import InputError, StreamError, UsageError
from aerovis.frame import Frame
from aerovis.sources.base import FrameSelection

if TYPE_CHECKING:
    from av.container import InputContainer

Policy = Literal["latest", "every"]
POLICIES: tuple[str, ...] = ("latest", "every")
#: Frames the `every` policy holds before the reader waits (and FFmpeg's buffer takes over).
EVERY_QUEUE_FRAMES = 64


class StreamUnavailable(Exception):
    """Raised by `LiveSource.open_stream` when this attempt cannot reach the stream but a
    later one may (a camera still booting refuses connections; a publisher sent the wrong
    stream key): the attempt counts as one that received nothing, `--reconnect` tries again,
    and when no attempt is left the run ends (exit 4) with `reason` and `hint`."""

    def __init__(self, reason: str, hint: str) -> None:
        super().__init__(reason)
        self.reason = reason
        self.hint = hint


@dataclass
class _Slot:
    """What the reader hands to the consumer under the `latest` policy."""

    frame: Frame | None = None
    dropped: int = 0
    failure: BaseException | None = None


class LiveSource:
    """Frames of a live stream; iteration ends only by error, interruption or `stop`.

    Subclasses set `scheme` and `format_hint` and implement `open_stream`."""

    live = True
    #: The URL scheme, for thread names and messages.
    scheme = "live"
    #: The source listens for a sender that pushes to it (UDP, RTP, an RTMP publisher)
    #: rather than connecting to a server: a retry listens again at once, with no backoff.
    listens = False
    #: A probe that found no video may find it in the next packets (MPEG-TS over UDP names
    #: its streams in tables a sender repeats): open again until the timeout.
    reprobes = False
    #: The protocol tells the end of a stream (an RTSP BYE, FLV's end, a closed connection);
    #: RTP over UDP does not: its packets just stop, as when the link is lost.
    signals_end = True
    #: The fix suggested when data arrives that does not decode.
    format_hint = "check what the sender sends"
    #: FFmpeg's low-delay decoding: frames out as soon as decoded, in decoding order. A
    #: protocol whose frames carry timestamps and may hold B-frames turns it off, so that
    #: the decoder puts them back in display order.
    low_delay_decoder = True
    #: The fix suggested when no video came for `--timeout` seconds.
    silence_hint = "check the sender and the port; --reconnect N retries, --timeout S waits longer"

    def __init__(
        self, url: str, policy: Policy = "latest", timeout_s: float = 10.0, reconnect: int = 0,
        status: Callable[[str], None] = lambda message: None,
        selection: FrameSelection | None = None,
    ) -> None:
        if policy not in POLICIES:
            raise UsageError(f"unknown --live policy {policy!r}", "use latest or every")
        self.name = url
        self.policy = policy
        self.timeout_s = timeout_s
        self.reconnect = reconnect
        self.status = status
        self.selection = selection or FrameSelection()
        self.broken_frames = 0
        #: Frames that arrived before the first keyframe (a stream joined mid-way).
        self.before_keyframe = 0
        self.should_stop: Callable[[], bool] = lambda: False
        #: When the open stream last gave a picture (or was opened), monotonic seconds: a
        #: reader fed bytes that never make a picture gives up --timeout after it.
        self.last_picture_at = time.monotonic()
        #: Why the sender could not be reached, when that is known (a TCP connection
        #: refused): said instead of "never started".
        self.unreachable: str | None = None
        #: How the last connection ended, when the protocol knows (a TCP server that
        #: closed it): said instead of "lost or ended (no video for S s)".
        self.end_reason: str | None = None

    def open_stream(self, timeout_s: float) -> tuple[InputContainer | None, int]:
        """Open the stream: (container, 0) once FFmpeg recognises it, or (None, bytes that
        arrived) when `timeout_s` passed first. Raises av.error.InvalidDataError for data
        that is not video (the reader keeps listening until its deadline) and OSError when
        the stream cannot be opened at all (see `open_failed`)."""
        raise NotImplementedError

    def open_failed(self, error: OSError) -> Exception:
        """The error to raise when opening the stream failed with `error`."""
        return InputError(f"cannot open {self.name}: {error.strerror or error}")

    def pictures_stalled(self) -> bool:
        """Whether the open stream has given no picture for --timeout (bytes arrive, but
        nothing decodes: the demuxer would wait for a start code forever)."""
        return time.monotonic() - self.last_picture_at > self.timeout_s

    def expected_frames(self) -> int | None:
        return None

    def stream_report(self) -> list[str]:
        """Lines for the run's summary on what the protocol saw (loss, reordering)."""
        return []

    def frame_time(self, picture_time: float | None, since_start_s: float) -> float | None:
        """A frame's `t`: the stream's own time; a stream without a clock (raw H.264) gets the
        seconds since aerovis started listening. A protocol whose packets carry time (RTP,
        FLV) returns None for a frame whose packet has none, rather than mix the clocks."""
        return picture_time if picture_time is not None else since_start_s

    def __iter__(self) -> Iterator[Frame]:
        """Frames as the policy hands them over. `--start` skips the stream's first decoded
        frames, `--stride` keeps every n-th frame handed over, `--max-frames` ends the run
        (normally) after that many."""
        reader = _Reader(self)
        reader.start()
        selection, handed, emitted = self.selection, 0, 0
        try:
            for frame in reader.frames():
                if frame.index < selection.start:
                    continue
                handed += 1
                if (handed - 1) % selection.stride:
                    continue
                yield frame
                emitted += 1
                if selection.done(emitted):
                    return
        finally:
            reader.stop()


class Timeline:
    """A live stream's `t`, which never runs back: a sender that restarts starts its clock
    over (MPEG-TS, RTP), and so may a reconnect; `t` would jump back by the time sent
    before, and a rule that waits `for_s` from the last sighting would wait forever. A frame
    whose stream time is not after the last one's is placed as long after the last frame as
    the wall clock moved, and the frames after it follow their own clock from there. (A clock
    that leaps ahead is kept: a sender may push faster than real time.)"""

    def __init__(self) -> None:
        self._offset = 0.0
        self._last: tuple[float, float] | None = None  # (t, wall-clock time) of the last frame

    def place(self, stream_t: float | None, wall_s: float) -> float | None:
        """The frame's `t` from its stream time and the wall clock (monotonic seconds)."""
        if stream_t is None:
            return None
        if self._last is not None:
            last_t, last_wall = self._last
            waited = max(0.0, wall_s - last_wall)
            placed = stream_t + self._offset
            if placed <= last_t:
                self._offset = last_t + max(waited, 1e-3) - stream_t
        t = round(stream_t + self._offset, 6)
        self._last = (t, wall_s)
        return t


class _Reader:
    """The decoding thread and the hand-over to the consumer."""

    def __init__(self, source: LiveSource) -> None:
        self.source = source
        self._stop = threading.Event()
        self._changed = threading.Condition()
        self._slot = _Slot()
        self._queue: queue.Queue[Frame | BaseException] = queue.Queue(EVERY_QUEUE_FRAMES)
        self._thread = threading.Thread(target=self._run, name=f"aerovis-{source.scheme}",
                                        daemon=True)
        self._index = 0
        self._started = time.monotonic()
        self._timeline = Timeline()
        #: Why the last attempt could not reach the stream (a StreamUnavailable), if it could not.
        self._unavailable: StreamUnavailable | None = None
        #: Whether the last connection ended by the sender's end of stream or closing it
        #: (RTSP, RTMP) rather than by silence.
        self._sender_ended = False

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        with self._changed:
            self._changed.notify_all()
        # FFmpeg may be blocked in a read for up to its timeout; the thread is a daemon and
        # sees the stop as soon as that returns, so do not hold up Ctrl-C for it.
        self._thread.join(timeout=1.0)

    # consumer side ----------------------------------------------------------------------
    def frames(self) -> Iterator[Frame]:
        while not self.source.should_stop():
            item = self._next()
            if item is None:
                continue
            if isinstance(item, BaseException):
                raise item
            yield item

    def _next(self) -> Frame | BaseException | None:
        if self.source.policy == "every":
            try:
                return self._queue.get(timeout=0.2)
            except queue.Empty:
                return None
        with self._changed:
            if self._slot.frame is None and self._slot.failure is None:
                self._changed.wait(timeout=0.2)
            frame, self._slot.frame = self._slot.frame, None
            if frame is not None:  # the last frame before a failure still goes out
                frame.dropped, self._slot.dropped = self._slot.dropped, 0
                return frame
            return self._slot.failure

    # reader side ------------------------------------------------------------------------
    def _publish(self, frame: Frame) -> None:
        if self.source.policy == "every":
            frame.dropped = 0
            _put_unless_stopped(self._queue, frame, self._stop)
            return
        with self._changed:
            if self._slot.frame is not None:
                self._slot.dropped += 1
            self._slot.frame = frame
            self._changed.notify_all()

    def _fail(self, error: BaseException) -> None:
        if self.source.policy == "every":
            _put_unless_stopped(self._queue, error, self._stop)
            return
        with self._changed:
            self._slot.failure = error
            self._changed.notify_all()

    def _run(self) -> None:
        import av  # noqa: F401  (here: only live streams need PyAV; before "waiting for",
        # which a sender may take as the sign that the port is open: importing takes a while)

        source = self.source
        attempts_left = source.reconnect
        ever_received = False
        while not self._stop.is_set():
            source.status(f"waiting for {source.name}" if not ever_received
                          else f"reconnecting to {source.name}")
            try:
                received = self._receive_once()
            except BaseException as error:  # handed to the consumer, raised there
                self._fail(error)
                return
            ever_received = ever_received or received
            if self._stop.is_set():
                return
            if attempts_left <= 0:
                self._fail(self._ended(ever_received))
                return
            attempts_left -= 1
            if source.listens:
                # Nothing to knock on: listen again at once, or the datagrams that come
                # during a pause (the sender's first keyframe) are dropped with the socket.
                backoff = 0.0
            else:
                backoff = min(5.0, 0.5 * 2 ** (source.reconnect - attempts_left - 1))
            if self._unavailable:
                what = f"{source.name}: {self._unavailable.reason}"
            else:
                what = f"lost {source.name}" if received else (
                    f"nothing from {source.name} for {source.timeout_s:g} s")
            again = f"retrying in {backoff:g} s" if backoff else "listening again"
            source.status(f"{what}; {again} ({attempts_left} retries left)")
            self._stop.wait(backoff)

    def _receive_once(self) -> bool:
        """Open the stream and decode until it goes quiet; whether any frame arrived."""
        import av  # imported here: only live streams need PyAV

        source = self.source
        timeout = source.timeout_s
        deadline = time.monotonic() + timeout
        container = None
        self._unavailable = None
        self._sender_ended = False
        source.last_picture_at = time.monotonic()  # the demuxer's probing counts from here
        while container is None:
            try:
                container, arrived = source.open_stream(timeout)
            except StreamUnavailable as unavailable:
                self._unavailable = unavailable
                return False
            except av.error.InvalidDataError:
                # What arrived so far is no video FFmpeg can read (garbage, or a stream
                # joined mid-way); keep listening until the deadline.
                if time.monotonic() >= deadline or self._stop.is_set():
                    raise self._not_video() from None
                continue
            except OSError as error:
                raise source.open_failed(error) from None
            if container is None:  # the timeout passed with the demuxer still looking
                if arrived and not self._stop.is_set():
                    raise self._not_video(arrived)
                return False
            if (not container.streams.video and source.reprobes and time.monotonic() < deadline
                    and not self._stop.is_set()):
                # An MPEG-TS joined between its tables (PAT, PMT: a sender repeats them every
                # 0.1 s, more than a short probe holds at 5 Mbit/s and up) names no stream
                # yet: probe again on the next packets.
                container.close()
                container = None
        received = False
        undecodable = 0  # packets that gave no picture before this connection's first one
        # Packets that never make a picture (garbage that parses as packets, a stream with no
        # keyframe) keep the demuxer busy without a read timeout: --timeout counts from the
        # last picture, not from the last byte.
        source.last_picture_at = time.monotonic()
        size: tuple[int, int] | None = None

        def publish(pictures: list[Any], corrupt: bool = False) -> None:
            nonlocal received, undecodable, size
            for picture in pictures:
                if corrupt or picture.is_corrupt:
                    # Lost datagrams: the demuxer saw a gap, or the decoder concealed
                    # missing slices. Such a frame would show half an obstacle.
                    if received:
                        source.broken_frames += 1
                    else:
                        undecodable += 1
                    continue
                image: np.ndarray = picture.to_ndarray(format="bgr24")
                this_size = (picture.width, picture.height)
                if size is None:
                    back = "back: " if self._index else ""
                    source.status(f"{back}receiving {this_size[0]}x{this_size[1]} video")
                elif this_size != size:
                    source.status(f"resolution changed to {this_size[0]}x{this_size[1]}")
                size = this_size
                received = True
                now = time.monotonic()
                seconds = self._timeline.place(
                    source.frame_time(picture.time, now - self._started), now)
                self._publish(Frame(source=source.name, index=self._index, t=seconds,
                                    image=image))
                self._index += 1
                source.last_picture_at = time.monotonic()

        stream = None
        try:
            if not container.streams.video:
                raise StreamError(f"{source.name}: the stream carries no video track",
                                  "check what the sender sends")
            stream = container.streams.video[0]
            stream.thread_type = "SLICE"
            stream.thread_count = 1
            if source.low_delay_decoder:
                stream.codec_context.flags |= int(av.codec.context.Flags.low_delay)
            for packet in container.demux(stream):
                if self._stop.is_set():
                    break
                try:
                    decoded = packet.decode()
                except av.error.InvalidDataError:
                    if received:
                        source.broken_frames += 1
                    else:
                        undecodable += 1
                    if source.pictures_stalled():
                        break
                    continue
                published = self._index
                publish(decoded, packet.is_corrupt)
                if self._index == published and source.pictures_stalled():
                    # Packets, but no picture for --timeout (the packet that flushes the
                    # decoder's last pictures at the end is decoded before this).
                    undecodable += 0 if received else 1  # said as "no picture decodes"
                    break
            else:
                # the demuxer's end of stream: an RTSP BYE, FLV's end (RTP's packets only stop)
                self._sender_ended = source.signals_end
        except av.error.ExitError:
            pass  # read timeout: the stream went quiet
        except OSError:
            self._sender_ended = True  # the connection closed: the sender ended (or the link broke)
        except av.error.FFmpegError:
            source.broken_frames += 1
        finally:
            if stream is not None and not self._stop.is_set():
                # The pictures the decoder still holds (it keeps as many as the stream's
                # B-frames reorder): a stream that went quiet or closed ends with them.
                with contextlib.suppress(av.error.FFmpegError, ValueError):
                    publish(stream.codec_context.decode(None))
            container.close()
            source.before_keyframe += undecodable
        return received

    def _ended(self, ever_received: bool) -> StreamError:
        """Why the stream is over: lost (or ended: UDP has no end of stream, so a sender that
        stopped looks like a lost link), never started, or sent nothing that decodes."""
        source = self.source
        if self._unavailable is not None:
            lost = "the stream was lost, then " if ever_received else ""
            return StreamError(f"{source.name}: {lost}{self._unavailable.reason}",
                               self._unavailable.hint)
        if not ever_received and source.before_keyframe:
            packets, source.before_keyframe = source.before_keyframe, 0  # told here, not twice
            return StreamError(
                f"{source.name}: data arrives but no picture decodes from it ({packets} "
                "packets): it is not video FFmpeg can decode, or no keyframe came",
                source.format_hint,
            )
        if not ever_received and source.unreachable:
            return StreamError(
                f"{source.name}: {source.unreachable}",
                "check the address and that the sender serves video there; --reconnect N "
                "retries, --timeout S waits longer",
            )
        if ever_received and source.end_reason:
            return StreamError(f"{source.name}: {source.end_reason}",
                               "--reconnect N connects again when the sender is back")
        if ever_received and self._sender_ended:
            return StreamError(f"{source.name}: the sender ended the stream (or the connection "
                               "broke)", "--reconnect N waits for it again")
        what = "was lost or ended" if ever_received else "never started"
        return StreamError(
            f"{source.name}: the stream {what} (no video for {source.timeout_s:g} s)",
            source.silence_hint,
        )

    def _not_video(self, arrived: int = 0) -> StreamError:
        amount = f" ({arrived} bytes in {self.source.timeout_s:g} s)" if arrived else ""
        return StreamError(
            f"{self.source.name}: data arrives{amount} but it is not video FFmpeg can decode",
            self.source.format_hint,
        )


def _put_unless_stopped(target: queue.Queue, item: object, stop: threading.Event) -> None:
    """Put `item` unless `stop` is set first."""
    while not stop.is_set():
        try:
            target.put(item, timeout=0.2)
            return
        except queue.Full:
            continue
