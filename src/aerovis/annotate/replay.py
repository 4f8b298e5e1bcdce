"""`aerovis annotate`: draw saved detections on their input without detecting again.

Frames are matched to records by source and frame index. The record's source may be
written differently from the input given now (`./a.mp4`, an absolute path, a path on the
machine that ran detect): the same string, the same file, or else the same file name when
only one source has it. A detections file for another input is refused: no record matches,
a record names a frame the input does not have, or a box lies outside the frame.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from aerovis.errors import UsageError
from aerovis.frame import Frame
from aerovis.outputs import refuse_outputs_that_are_inputs
from aerovis.records import Record, load_frame_records
from aerovis.sinks.annotate import open_annotate_sink
from aerovis.sources.base import FrameSelection
from aerovis.sources.images import is_image_path
from aerovis.sources.resolve import resolve_inputs
from aerovis.sources.video import VideoSource


@dataclass
class ReplayStats:
    """What `annotate` drew."""

    frames: int = 0
    frames_with_detections: int = 0
    ignored_sources: int = 0


class RecordIndex:
    """Records by (source, frame), and which recorded source an input's frame belongs to."""

    def __init__(self, records: list[Record]) -> None:
        self.by_source: dict[str, dict[int, Record]] = defaultdict(dict)
        for record in records:
            self.by_source[record["source"]][record["frame"]] = record
        self._match_cache: dict[str, str | None] = {}
        self.used: set[tuple[str, int]] = set()

    def source_for(self, name: str) -> str | None:
        """The recorded source that `name` (a frame's source) is, if any."""
        if name not in self._match_cache:
            self._match_cache[name] = self._match(name)
        return self._match_cache[name]

    def _match(self, name: str) -> str | None:
        if name in self.by_source:
            return name
        real = os.path.realpath(name)
        for recorded in self.by_source:
            if os.path.realpath(recorded) == real:
                return recorded
        base = Path(name).name
        same_name = [r for r in self.by_source if Path(r.replace("\\", "/")).name == base]
        return same_name[0] if len(same_name) == 1 else None

    def matched_sources(self) -> set[str]:
        """The recorded sources some input frame was matched to."""
        return {s for s in self._match_cache.values() if s is not None}

    def record_for(self, frame: Frame) -> Record | None:
        """The frame's record; an image is its own source, so its index may differ (a folder
        run annotated one image at a time)."""
        recorded = self.source_for(frame.source)
        if recorded is None:
            return None
        records = self.by_source[recorded]
        index = frame.index
        if index not in records and is_image_path(Path(frame.source)) and len(records) == 1:
            index = next(iter(records))
        record = records.get(index)
        if record is not None:
            self.used.add((recorded, index))
        return record


def annotate_saved(input_text: str, detections: Path, out: str, scale: float = 1.0,
                   warn: Callable[[str], None] = lambda message: None) -> ReplayStats:
    """Draw the records of `detections` on the frames of `input_text` into `out`."""
    records = load_frame_records(detections)
    index = RecordIndex(records)
    sources = resolve_inputs([input_text], FrameSelection(), warn)
    if any(not isinstance(s, VideoSource) and getattr(s, "live", False) for s in sources):
        raise UsageError("annotate draws on files; a live stream is annotated by "
                         "`aerovis detect udp://... --annotate ...`")
    refuse_outputs_that_are_inputs([("-o", Path(out))], [detections])
    sink = open_annotate_sink(out, sources, scale, option="-o", allow_stream=False,
                              scale_option="--scale")
    stats = ReplayStats()
    try:
        for source in sources:
            for frame in source:
                record = index.record_for(frame)
                if record is None:
                    continue
                _check_fits(record, frame, detections)
                sink.write_frame(frame, record)
                stats.frames += 1
                stats.frames_with_detections += bool(record["detections"])
    finally:
        sink.close()
    _check_all_drawn(index, input_text, detections, stats)
    stats.ignored_sources = len(set(index.by_source) - index.matched_sources())
    return stats


def _check_fits(record: Record, frame: Frame, detections: Path) -> None:
    """A box outside the frame means the records were made on other pictures."""
    height, width = frame.image.shape[:2]
    for detection in record["detections"]:
        bbox = detection.get("bbox") if isinstance(detection, dict) else None
        if not isinstance(bbox, list) or len(bbox) != 4:
            continue
        x, y, w, h = bbox
        if x < -1 or y < -1 or x + w > width + 1 or y + h > height + 1:
            raise UsageError(
                f"{detections}: frame {frame.index} of {frame.source}: box {bbox} lies outside "
                f"the {width}x{height} frame, so these detections are for another input",
                "give the input the detections were made from")


def _check_all_drawn(index: RecordIndex, input_text: str, detections: Path,
                     stats: ReplayStats) -> None:
    if stats.frames == 0:
        shown = ", ".join(repr(s) for s in list(index.by_source)[:3])
        raise UsageError(f"{detections} has no record for a frame of {input_text} (its records "
                         f"are for {shown})", "give the input the detections were made from")
    for recorded in sorted(index.matched_sources()):
        missing = sorted(f for f in index.by_source[recorded] if (recorded, f) not in index.used)
        if missing:
            raise UsageError(
                f"{detections}: {len(missing)} record(s) of {recorded} name frames that "
                f"{input_text} does not have (first: frame {missing[0]}); the annotated output "
                "holds the frames that matched", "give the input the detections were made from")
