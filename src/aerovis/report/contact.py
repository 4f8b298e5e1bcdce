"""The contact sheet: annotated thumbnails of frames with detections, evenly spread.

Frames are read again from the input (`--input`) and matched to records the way `aerovis
annotate` matches them; at most `limit` are chosen, spread evenly over the run so that a
long flight is seen from start to end, and decoding stops once the last chosen frame of a
video has been read.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import cv2
import numpy as np

from aerovis.annotate.overlay import draw_record
from aerovis.annotate.replay import RecordIndex
from aerovis.errors import UsageError
from aerovis.records import Record
from aerovis.sources.base import FrameSelection
from aerovis.sources.resolve import resolve_inputs
from aerovis.sources.video import VideoSource

T = TypeVar("T")


@dataclass
class Thumbnail:
    """One annotated frame, shrunk and JPEG-encoded, with what its caption says."""

    source: str
    frame: int
    t: float | None
    labels: list[str]
    jpeg: bytes
    size: tuple[int, int]


def pick_evenly(items: list[T], limit: int) -> list[T]:
    """At most `limit` of `items`, first and last included, evenly spaced."""
    if len(items) <= limit:
        return list(items)
    if limit == 1:
        return [items[0]]
    return [items[round(i * (len(items) - 1) / (limit - 1))] for i in range(limit)]


def contact_sheet(input_text: str, records: list[Record], limit: int, width_px: int = 320,
                  warn: Callable[[str], None] = lambda message: None) -> list[Thumbnail]:
    """Thumbnails of up to `limit` frames with detections, read from `input_text`."""
    index = RecordIndex(records)
    sources = resolve_inputs([input_text], FrameSelection(), warn)
    if any(getattr(s, "live", False) for s in sources):
        raise UsageError("--input must be the file or folder the records were made from",
                         "a live stream cannot be read again")
    chosen = pick_evenly([r for r in records if r["detections"]], limit)
    wanted = {(r["source"], r["frame"]) for r in chosen}
    thumbnails: list[Thumbnail] = []
    matched_any = False
    for source in sources:
        for frame in source:
            record = index.record_for(frame)
            if record is None:
                continue
            matched_any = True
            key = (record["source"], record["frame"])
            if key in wanted:
                thumbnails.append(_thumbnail(frame.image, record, width_px))
                wanted.discard(key)
            if isinstance(source, VideoSource) and not any(
                    k[0] == record["source"] for k in wanted):
                break  # nothing more to read from this video
    if not matched_any:
        raise UsageError(f"--input {input_text}: none of its frames has a record in the "
                         "detections file", "give the input the detections were made from")
    return thumbnails


def _thumbnail(image: np.ndarray, record: Record, width_px: int) -> Thumbnail:
    drawn = draw_record(image, record).image
    height, width = drawn.shape[:2]
    scale = min(1.0, width_px / width)
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    small = cv2.resize(drawn, size, interpolation=cv2.INTER_AREA)
    ok, encoded = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 82])
    assert ok
    labels = sorted({str(d.get("label", "?")) for d in record["detections"]})
    return Thumbnail(source=record["source"], frame=record["frame"], t=record.get("t"),
                     labels=labels, jpeg=encoded.tobytes(), size=size)
