"""What a detections file holds when there is no truth to score it against."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from aerovis.evaluation.records import Record


@dataclass(frozen=True)
class LabelCount:
    label: str
    detections: int
    frames: int


@dataclass(frozen=True)
class Summary:
    """Frames, sources and detections per label of one detections file."""

    frames: int
    sources: int
    frames_with_detections: int
    labels: list[LabelCount]

    def to_json(self) -> dict[str, Any]:
        return {"frames": self.frames, "sources": self.sources,
                "frames_with_detections": self.frames_with_detections,
                "labels": [asdict(c) for c in self.labels]}


def summarise(records: Sequence[Record]) -> Summary:
    detections: Counter[str] = Counter()
    frames: Counter[str] = Counter()
    for record in records:
        labels = [b.label for b in record.boxes]
        detections.update(labels)
        frames.update(set(labels))
    rows = [LabelCount(label, detections[label], frames[label]) for label in sorted(detections)]
    return Summary(len(records), len({r.source for r in records}),
                   sum(bool(r.boxes) for r in records), rows)
