"""What the report shows, computed from the records alone: counts and per-frame series.

Pure functions over records, so the plots, the page's embedded data and the tests all read
the same numbers.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass, field
from typing import Any

from aerovis.records import Record


@dataclass
class LabelSeries:
    """One label's values over the frames of a source, each with its time (x)."""

    center_x: list[tuple[float, float]] = field(default_factory=list)
    center_y: list[tuple[float, float]] = field(default_factory=list)
    radius_px: list[tuple[float, float]] = field(default_factory=list)
    area_px: list[tuple[float, float]] = field(default_factory=list)
    area_m2: list[float] = field(default_factory=list)
    confidence: list[float] = field(default_factory=list)


@dataclass
class SourceSeries:
    """Everything the report says about one source."""

    source: str
    time_axis: str  # "t" (seconds) or "frame"
    frames: int = 0
    frames_with_detections: int = 0
    first_frame: int = 0
    last_frame: int = 0
    span_s: float | None = None
    detections_per_label: Counter[str] = field(default_factory=Counter)
    frames_per_label: Counter[str] = field(default_factory=Counter)
    #: (x, detections of each label in that frame) for every frame, labels in `labels` order.
    per_frame: list[tuple[float, dict[str, int]]] = field(default_factory=list)
    labels: dict[str, LabelSeries] = field(default_factory=lambda: defaultdict(LabelSeries))


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def group_by_source(records: list[Record]) -> dict[str, list[Record]]:
    """Records per source, in the order the sources first appear."""
    groups: dict[str, list[Record]] = {}
    for record in records:
        groups.setdefault(record["source"], []).append(record)
    return groups


def source_series(source: str, records: list[Record]) -> SourceSeries:
    """The counts and series of one source's records."""
    timed = all(_number(r.get("t")) is not None for r in records)
    series = SourceSeries(source=source, time_axis="t" if timed else "frame")
    series.frames = len(records)
    series.first_frame = min(r["frame"] for r in records)
    series.last_frame = max(r["frame"] for r in records)
    if timed:
        times = [float(r["t"]) for r in records]
        series.span_s = round(max(times) - min(times), 3)
    for record in records:
        x = float(record["t"]) if timed else float(record["frame"])
        detections = [d for d in record["detections"] if isinstance(d, dict)]
        series.frames_with_detections += bool(detections)
        counts = Counter(str(d.get("label", "?")) for d in detections)
        series.per_frame.append((x, dict(counts)))
        series.detections_per_label.update(counts)
        series.frames_per_label.update(counts.keys())
        for detection in detections:
            _add_detection(series.labels[str(detection.get("label", "?"))], x, detection)
    return series


def _add_detection(label: LabelSeries, x: float, detection: dict[str, Any]) -> None:
    center = detection.get("center")
    if isinstance(center, list) and len(center) == 2:
        cx, cy = _number(center[0]), _number(center[1])
        if cx is not None and cy is not None:
            label.center_x.append((x, cx))
            label.center_y.append((x, cy))
    for key, target in (("radius_px", label.radius_px), ("area_px", label.area_px)):
        value = _number(detection.get(key))
        if value is not None:
            target.append((x, value))
    for key, values in (("area_m2", label.area_m2), ("confidence", label.confidence)):
        value = _number(detection.get(key))
        if value is not None:
            values.append(value)
