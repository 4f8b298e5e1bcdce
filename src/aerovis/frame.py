"""The values that flow through a pipeline: frames in, detections and frame records out."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(slots=True)
class Frame:
    """One decoded image and where it came from.

    `index` is the frame's position in its source (0-based, counting skipped frames too) and
    `t` its time in seconds from the source's clock, or None where the source has none.
    """

    source: str
    index: int
    t: float | None
    image: np.ndarray
    #: Live streams only: frames decoded but skipped since the previous processed frame.
    dropped: int | None = None


@dataclass(slots=True)
class Blob:
    """A candidate region (one contour) that later stages measure, filter and label."""

    points: np.ndarray
    area_px: float
    bbox: tuple[int, int, int, int]
    center: tuple[float, float]
    label: str | None = None
    #: The simplified polygon of the outline, once a `polygon` stage ran.
    approx: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(slots=True)
class Detection:
    """A labelled result; `extra` holds what its stages add (`radius_px`, `vertices`, ...)."""

    label: str
    bbox: tuple[int, int, int, int]
    center: tuple[float, float]
    area_px: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_record(self) -> dict[str, Any]:
        """The JSON-lines form: fixed keys first, rounded so output is stable and readable."""
        record: dict[str, Any] = {
            "label": self.label,
            "bbox": [int(v) for v in self.bbox],
            "center": [round(float(self.center[0]), 2), round(float(self.center[1]), 2)],
            "area_px": round(float(self.area_px), 1),
        }
        for key, value in self.extra.items():
            record[key] = _plain(value)
        return record


def _plain(value: Any) -> Any:
    """Convert numpy scalars and tuples into JSON-ready Python values (floats to 3 places)."""
    kind = type(value)
    if kind is int or kind is str or value is None:  # most values (polygon vertices): as is
        return value
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return round(float(value), 3)
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def frame_record(
    frame: Frame, detections: list[Detection], fields: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The JSON-lines record of one processed frame (schema frame-record.v1);
    `fields` are frame-level values stages added, such as `proceed`."""
    record: dict[str, Any] = {
        "source": frame.source,
        "frame": frame.index,
        "t": None if frame.t is None else round(frame.t, 3),
    }
    if frame.dropped is not None:
        record["dropped"] = frame.dropped
    for key, value in (fields or {}).items():
        record[key] = _plain(value)
    record["detections"] = [d.to_record() for d in detections]
    return record


def event_record(frame: Frame, event: dict[str, Any]) -> dict[str, Any]:
    """The JSON-lines record of one event (schema event-record.v1): where and when, then the
    `event` and what caused it. It follows its frame's record in the stream."""
    record: dict[str, Any] = {
        "source": frame.source,
        "frame": frame.index,
        "t": None if frame.t is None else round(frame.t, 3),
    }
    for key, value in event.items():
        record[key] = _plain(value)
    return record
