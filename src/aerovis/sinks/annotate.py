"""Choose and open the annotation sink for `--annotate TARGET` from the sources it will see.

- one video file or one live stream → an H.264 MP4 (TARGET ends in `.mp4`);
- images, folders, globs of images → a folder of annotated images, same names;
- `udp://HOST:PORT` → a live MPEG-TS stream, whatever the inputs.

Every mismatch is refused before any frame is read, with the fix in the message.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

from aerovis.errors import OutputError, UsageError
from aerovis.outputs import refuse_outputs_that_are_inputs
from aerovis.sinks.annotated_images import AnnotatedImagesSink
from aerovis.sinks.annotated_stream import AnnotatedStreamSink
from aerovis.sinks.annotated_video import DEFAULT_RATE, AnnotatedVideoSink, video_rate
from aerovis.sinks.frames import FrameSink
from aerovis.sources.base import Source
from aerovis.sources.images import ImageSequenceSource
from aerovis.sources.names import is_utf8_name, shown_name
from aerovis.sources.video import VIDEO_SUFFIXES, VideoSource


def open_annotate_sink(
    target: str, sources: Sequence[Source], scale: float = 1.0,
    report: Callable[[str], None] = lambda message: None, option: str = "--annotate",
    allow_stream: bool = True, scale_option: str = "--annotate-scale",
) -> FrameSink:
    """The sink that writes annotated frames of `sources` to `target`; `option` and
    `scale_option` name the flags in messages."""
    if not is_utf8_name(target):
        raise OutputError(f"cannot write {option} {shown_name(target)}: the name is not valid "
                          "UTF-8 (OpenCV cannot open it)", "give a UTF-8 name")
    if not 0 < scale <= 1:
        raise UsageError(f"{scale_option} {scale} is outside (0, 1]",
                         "give a factor such as 0.5 to shrink the annotated frames")
    if target.startswith("udp://"):
        if not allow_stream:
            raise UsageError(f"{option} {target}: a live stream is written by "
                             "`aerovis detect --annotate udp://...`", "give a file or folder")
        return AnnotatedStreamSink(target, scale=scale, report=report)
    if "://" in target:
        raise UsageError(f"unsupported {option} {target!r}",
                         "give a .mp4 file, a folder, or udp://HOST:PORT")
    path = Path(target)
    moving = [s for s in sources if not isinstance(s, ImageSequenceSource)]
    if moving:
        return _video_sink(path, sources, moving, scale, option)
    return _images_sink(path, sources, scale, option)


def _video_sink(path: Path, sources: Sequence[Source], moving: Sequence[Source], scale: float,
                option: str) -> AnnotatedVideoSink:
    names = ", ".join(s.name for s in sources)
    if len(sources) > 1:
        raise UsageError(f"{option} {path}: one MP4 holds one video, but the inputs are {names}",
                         "run once per video, or annotate images into a folder")
    if path.is_dir() or str(path).endswith(("/", "\\")):
        raise UsageError(f"{option} {path} is a folder, but {names} is a video",
                         "give a file name ending in .mp4")
    if path.suffix.lower() != ".mp4":
        raise UsageError(f"{option} {path}: a video input is annotated into an H.264 .mp4",
                         f"name the file {path.with_suffix('.mp4').name}")
    source = moving[0]
    rate = DEFAULT_RATE
    if isinstance(source, VideoSource):
        refuse_outputs_that_are_inputs([(option, path)], [source.path])
        rate = video_rate(source.path)
    return AnnotatedVideoSink(path, rate=rate, scale=scale)


def _images_sink(path: Path, sources: Sequence[Source], scale: float,
                 option: str) -> AnnotatedImagesSink:
    if path.suffix.lower() in VIDEO_SUFFIXES:
        raise UsageError(f"{option} {path} names a video, but the inputs are images",
                         "give a folder: the annotated images are written there, same names")
    images = [p for s in sources if isinstance(s, ImageSequenceSource) for p in s.paths]
    repeated = [name for name, n in Counter(p.name for p in images).items() if n > 1]
    if repeated:
        raise UsageError(f"{option} {path}: several input images are named {repeated[0]}",
                         "annotate each folder into a folder of its own")
    for image in images:
        refuse_outputs_that_are_inputs([(option, path / image.name)], [image])
    return AnnotatedImagesSink(path, scale=scale)
