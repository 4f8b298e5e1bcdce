"""Turn command-line inputs (files, folders, globs) into sources, before any frame is read."""

from __future__ import annotations

import os
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from aerovis.errors import InputError, UsageError
from aerovis.schemes import lower_scheme
from aerovis.sources.base import FrameSelection, Source
from aerovis.sources.globbing import glob_media
from aerovis.sources.images import ImageSequenceSource, is_image_path, natural_key
from aerovis.sources.names import check_utf8_name, utf8_named
from aerovis.sources.rtmp import RtmpSource
from aerovis.sources.rtsp import RtspSource, RtspTransport
from aerovis.sources.udp import Policy, StreamFormat, UdpSource
from aerovis.sources.video import VideoSource

_GLOB_CHARS = frozenset("*?[")


@dataclass(frozen=True)
class StreamOptions:
    """How live inputs are read (`--format`, `--live`, `--timeout`, `--reconnect`; for
    rtp:// and tcp:// `--codec`, `--rtp-payload-type`, `--sdp`, `--framing`; for rtsp://
    `--rtsp-transport`)."""

    stream_format: StreamFormat = "auto"
    policy: Policy = "latest"
    timeout_s: float = 10.0
    reconnect: int = 0
    codec: str | None = None
    rtp_payload_type: int | None = None
    sdp: Path | None = None
    framing: str = "raw"
    #: `--rtsp-transport`: how an rtsp:// server sends its RTP packets.
    rtsp_transport: RtspTransport = "tcp"


def resolve_inputs(
    inputs: list[str], selection: FrameSelection, warn: Callable[[str], None],
    stream: StreamOptions | None = None, status: Callable[[str], None] = lambda m: None,
) -> list[Source]:
    """One source per video, image, folder, glob or `udp://` stream, in the order given.

    Raises InputError (exit 3) for a missing path, an empty folder or glob, or a file that
    is no video; files in a folder that are not images are skipped with a warning.
    """
    stream = stream or StreamOptions()
    inputs = [lower_scheme(text) for text in inputs]
    check_protocol_options(inputs, stream)
    sources: list[Source] = []
    for text in inputs:
        protocol_source = rtp_tcp_srt_source(text, selection, stream, status)
        if protocol_source is not None:
            sources.append(protocol_source)
            continue
        if text.startswith("udp://"):
            sources.append(UdpSource(text, stream.stream_format, stream.policy,
                                     stream.timeout_s, stream.reconnect, status, selection))
            continue
        if text.startswith("rtsp://"):
            sources.append(_rtsp_source(text, stream, status, selection))
            continue
        if text.startswith("rtmp://"):
            sources.append(_rtmp_source(text, stream, status, selection))
            continue
        if "://" in text:
            scheme = text.split("://", 1)[0]
            raise UsageError(
                f"unsupported input {text!r}: {scheme}:// is not a source aerovis reads",
                "give udp://, rtp://, tcp://, rtsp:// or rtmp:// streams, video files, images, "
                "folders or globs",
            )
        path = Path(text)
        check_utf8_name(path)
        if path.is_dir():
            sources.append(_folder_source(text, path, selection, warn))
        elif path.is_file():
            sources.append(_file_source(text, path, selection))
        elif _GLOB_CHARS & set(text):
            sources.extend(_glob_sources(text, selection, warn))
        elif path.exists():
            raise InputError(f"{text} is {_kind_of(path)}, not a video, image or folder",
                             "give a file, a folder of images or a quoted glob")
        elif text == "-":
            raise UsageError("aerovis does not read video from stdin (-)",
                             "save the stream to a file, or send it to a udp:// port")
        else:
            raise InputError(f"no such file or folder: {text}", "check the path")
    return sources


def _rtsp_source(text: str, stream: StreamOptions, status: Callable[[str], None],
                 selection: FrameSelection) -> RtspSource:
    """`rtsp://[USER:PASSWORD@]HOST[:PORT]/PATH`: aerovis is the client of a camera's server."""
    return RtspSource(text, stream.rtsp_transport, stream.policy, stream.timeout_s,
                      stream.reconnect, status, selection)


def _rtmp_source(text: str, stream: StreamOptions, status: Callable[[str], None],
                 selection: FrameSelection) -> RtmpSource:
    """`rtmp://@:PORT/APP/KEY`: aerovis is the server a drone's app publishes to."""
    return RtmpSource(text, stream.policy, stream.timeout_s, stream.reconnect, status,
                      selection)


def _kind_of(path: Path) -> str:
    """What a path that is neither a regular file nor a folder is, in words."""
    info = path.stat()
    if stat.S_ISCHR(info.st_mode):
        return "a character device" + (" (it is always empty)" if path.resolve() ==
                                       Path(os.devnull).resolve() else "")
    if stat.S_ISBLK(info.st_mode):
        return "a block device"
    if stat.S_ISFIFO(info.st_mode):
        return "a pipe (aerovis needs a file it can seek in)"
    if stat.S_ISSOCK(info.st_mode):
        return "a socket"
    return "not a regular file"


def _file_source(text: str, path: Path, selection: FrameSelection) -> Source:
    if is_image_path(path):
        return ImageSequenceSource(text, [path], selection)
    return VideoSource(path, selection, name=text)


def _folder_source(
    text: str, folder: Path, selection: FrameSelection, warn: Callable[[str], None]
) -> Source:
    files = sorted((p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")),
                   key=natural_key)
    files = utf8_named(files, text, warn)
    images = [p for p in files if is_image_path(p)]
    skipped = [p.name for p in files if not is_image_path(p)]
    if not images:
        raise InputError(
            f"no images in folder {text}",
            "point at a folder of .png, .jpg, .bmp or .tif files",
        )
    if skipped:
        shown = ", ".join(skipped[:5]) + (" ..." if len(skipped) > 5 else "")
        warn(f"{text}: skipped {len(skipped)} file(s) that are not images: {shown}")
    return ImageSequenceSource(text, images, selection)


def _glob_sources(
    pattern: str, selection: FrameSelection, warn: Callable[[str], None]
) -> list[Source]:
    images, videos = glob_media(pattern, warn)
    sources: list[Source] = [ImageSequenceSource(pattern, images, selection)] if images else []
    sources.extend(VideoSource(p, selection) for p in videos)
    return sources


def files_read(sources: list[Source]) -> list[Path]:
    """Every file the sources will read (for refusing an output that would overwrite one)."""
    files: list[Path] = []
    for source in sources:
        if isinstance(source, ImageSequenceSource):
            files.extend(source.paths)
        elif isinstance(source, VideoSource):
            files.append(source.path)
    return files


def rtp_tcp_srt_source(
    text: str, selection: FrameSelection, stream: StreamOptions,
    status: Callable[[str], None],
) -> Source | None:
    """The source for an rtp:// or tcp:// input (None for other inputs); srt:// is refused
    with what to use instead."""
    if text.startswith("rtp://"):
        from aerovis.sources.rtp import RtpSource, rtp_settings
        from aerovis.sources.udp import parse_udp_url

        address = parse_udp_url(text, scheme="rtp")
        settings = rtp_settings(stream.rtp_payload_type, stream.codec, stream.sdp, address.port)
        return RtpSource(text, settings, stream.policy, stream.timeout_s, stream.reconnect,
                         status, selection)
    if text.startswith("tcp://"):
        from aerovis.sources.tcp import TcpSource

        return TcpSource(text, stream.codec or "h264", stream.framing, stream.policy,
                         stream.timeout_s, stream.reconnect, status, selection)
    if text.startswith("srt://"):
        raise UsageError(
            f"{text}: aerovis does not read SRT (the FFmpeg inside PyAV is built without it)",
            "relay it to UDP, e.g. `ffmpeg -i 'srt://HOST:PORT' -c copy -f mpegts "
            "udp://127.0.0.1:5000`, and read udp://@:5000",
        )
    return None


#: The schemes of live inputs (streams that `--live`, `--timeout` and `--reconnect` govern).
LIVE_SCHEMES = ("udp", "rtp", "tcp", "rtsp", "rtmp")


def names_scheme(text: str, *schemes: str) -> bool:
    """Whether an input argument is a URL of one of `schemes`."""
    return text.startswith(tuple(f"{s}://" for s in schemes))


def is_live_input(text: str) -> bool:
    """Whether an input argument names a live stream rather than files."""
    return names_scheme(text, *LIVE_SCHEMES)


def check_protocol_options(inputs: list[str], stream: StreamOptions) -> None:
    """Options of one protocol given without an input of it are refused: they would do
    nothing."""
    def given_for(*schemes: str) -> bool:
        return any(names_scheme(text, *schemes) for text in inputs)

    if (stream.rtp_payload_type is not None or stream.sdp is not None) and not given_for("rtp"):
        option = "--sdp" if stream.sdp is not None else "--rtp-payload-type"
        raise UsageError(f"{option} is for rtp:// inputs", "give an rtp://@:PORT input")
    if stream.framing != "raw" and not given_for("tcp"):
        raise UsageError("--framing is for tcp:// inputs",
                         "give tcp://HOST:PORT (the AR.Drone 2.0: tcp://192.168.1.1:5555)")
    if stream.stream_format != "auto" and not given_for("udp"):
        raise UsageError("--format is for udp:// inputs",
                         "give a udp://@:PORT input; files and other streams name their format")
    if stream.reconnect and not given_for(*LIVE_SCHEMES):
        raise UsageError("--reconnect is for live inputs (udp://, rtp://, tcp://, rtsp://, "
                         "rtmp://)", "a file is read once; drop --reconnect")
    if stream.codec is not None and not given_for("rtp", "tcp"):
        raise UsageError("--codec is for rtp:// and tcp:// inputs",
                         "for raw H.265 over udp:// give --format h265; MPEG-TS names its codec")
