"""Per-label precision, recall, F1, centre and area errors over paired frames.

Counts are summed over frames; the `all` row sums the per-label counts (a detection must carry
the truth object's label to count). Area error is |detected - true| / true `area_m2` over the
matched pairs where both have one. A false detection "on an empty frame" is one on a frame
whose truth has no object at all.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from aerovis.evaluation.correspond import FramePair
from aerovis.evaluation.matching import MatchMode, match_frame
from aerovis.evaluation.records import Box

ALL = "all"


@dataclass
class _Tally:
    truth: int = 0
    detected: int = 0
    matched: int = 0
    false_on_empty: int = 0
    center_errors: list[float] = field(default_factory=list)
    area_errors: list[float] = field(default_factory=list)
    area_missing: int = 0
    area_truths: int = 0

    def add(self, other: _Tally) -> None:
        self.truth += other.truth
        self.detected += other.detected
        self.matched += other.matched
        self.false_on_empty += other.false_on_empty
        self.center_errors += other.center_errors
        self.area_errors += other.area_errors
        self.area_missing += other.area_missing
        self.area_truths += other.area_truths


def _ratio(a: int, b: int) -> float | None:
    return a / b if b else None


def _percentile(values: Sequence[float], q: float) -> float | None:
    return float(np.percentile(np.asarray(values), q)) if values else None


@dataclass(frozen=True)
class LabelScore:
    """The scores of one label (or of all labels together)."""

    label: str
    truth: int
    detected: int
    matched: int
    precision: float | None
    recall: float | None
    f1: float | None
    center_error_median_px: float | None
    center_error_p95_px: float | None
    #: Mean |detected - true| / true area_m2 over the matched pairs that both have one.
    area_error_mean: float | None
    area_error_p95: float | None
    #: Matched pairs whose truth has area_m2 but whose detection has none.
    area_missing: int
    area_truths: int
    false_on_empty: int

    @classmethod
    def of(cls, label: str, tally: _Tally) -> LabelScore:
        precision = _ratio(tally.matched, tally.detected)
        recall = _ratio(tally.matched, tally.truth)
        f1 = (2 * tally.matched / (tally.truth + tally.detected)
              if tally.truth + tally.detected else None)
        mean_area = (sum(tally.area_errors) / len(tally.area_errors)
                     if tally.area_errors else None)
        return cls(label, tally.truth, tally.detected, tally.matched, precision, recall, f1,
                   _percentile(tally.center_errors, 50), _percentile(tally.center_errors, 95),
                   mean_area, _percentile(tally.area_errors, 95), tally.area_missing,
                   tally.area_truths, tally.false_on_empty)


@dataclass(frozen=True)
class Report:
    """What `aerovis eval` prints: the match rule, frame counts and a row per label."""

    match: str
    min_iou: float | None
    frames: int
    empty_frames: int
    sources: int
    labels: list[LabelScore]
    overall: LabelScore

    def to_json(self) -> dict[str, Any]:
        def clean(row: LabelScore) -> dict[str, Any]:
            return {k: (round(v, 4) if isinstance(v, float) else v)
                    for k, v in asdict(row).items()}
        return {"match": self.match, "iou": self.min_iou, "frames": self.frames,
                "empty_frames": self.empty_frames, "sources": self.sources,
                "labels": [clean(r) for r in self.labels], "all": clean(self.overall)}


def _score_frame(truth: Sequence[Box], detected: Sequence[Box], mode: MatchMode,
                 min_iou: float, tallies: dict[str, _Tally]) -> None:
    empty = not truth
    for label in sorted({b.label for b in truth} | {b.label for b in detected}):
        t = [b for b in truth if b.label == label]
        d = [b for b in detected if b.label == label]
        result = match_frame(t, d, mode, min_iou)
        tally = tallies.setdefault(label, _Tally())
        tally.truth += len(t)
        tally.detected += len(d)
        tally.matched += len(result.pairs)
        tally.false_on_empty += len(d) if empty else 0
        tally.area_truths += sum(b.area_m2 is not None and b.area_m2 > 0 for b in t)
        for true_box, found in result.pairs:
            tally.center_errors.append(math.dist(true_box.center, found.center))
            if true_box.area_m2 is None or true_box.area_m2 <= 0:
                continue
            if found.area_m2 is None:
                tally.area_missing += 1
            else:
                tally.area_errors.append(abs(found.area_m2 - true_box.area_m2)
                                         / true_box.area_m2)


def evaluate(pairs: Iterable[FramePair], mode: MatchMode = "iou", min_iou: float = 0.5,
             labels: Sequence[str] | None = None) -> Report:
    """Score every paired frame; `labels` keeps only those labels (on both sides)."""
    wanted = set(labels) if labels else None
    tallies: dict[str, _Tally] = {}
    frames = empty = 0
    sources: set[str] = set()
    for pair in pairs:
        truth = [b for b in pair.truth.boxes if wanted is None or b.label in wanted]
        found = [b for b in pair.detected.boxes if wanted is None or b.label in wanted]
        _score_frame(truth, found, mode, min_iou, tallies)
        frames += 1
        empty += not truth
        sources.add(pair.source)
    for label in wanted or ():
        tallies.setdefault(label, _Tally())
    total = _Tally()
    for tally in tallies.values():
        total.add(tally)
    rows = [LabelScore.of(label, tallies[label]) for label in sorted(tallies)]
    return Report(mode, min_iou if mode == "iou" else None, frames, empty, len(sources),
                  rows, LabelScore.of(ALL, total))
