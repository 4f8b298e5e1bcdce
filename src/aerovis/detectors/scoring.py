"""Score person detections against boxed truth: hits, misses and false persons.

The truth format is that of `../shared/photos/people/truth.jsonl`: per image the `persons` a
detector should find and `ignore` boxes of people it need not find (too small, hidden, cut
by the frame). A detection is a hit when it overlaps a not yet matched person by IoU >= 0.5
(most confident first); one that matches no person but lies at least half inside an ignore
box counts neither way; anything else is a false person (a second box on one person too).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from aerovis.boxes import Box, inside_fraction, iou


@dataclass(frozen=True, slots=True)
class TruthImage:
    """One image's truth."""

    file: str
    view: str
    persons: list[Box]
    ignore: list[Box]


@dataclass
class Tally:
    """Counts over a set of images."""

    images: int = 0
    persons: int = 0
    hits: int = 0
    false: int = 0
    per_image_false: list[int] = field(default_factory=list)

    @property
    def recall(self) -> float:
        return self.hits / self.persons if self.persons else 0.0

    @property
    def precision(self) -> float:
        found = self.hits + self.false
        return self.hits / found if found else 1.0

    @property
    def false_per_image(self) -> float:
        return self.false / self.images if self.images else 0.0

    def add(self, other: Tally) -> None:
        self.images += other.images
        self.persons += other.persons
        self.hits += other.hits
        self.false += other.false
        self.per_image_false += other.per_image_false


def load_truth(path: Path) -> list[TruthImage]:
    """The images of a truth.jsonl file."""
    images = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip():
            row = json.loads(line)
            images.append(TruthImage(row["file"], row["view"],
                                     [tuple(b) for b in row.get("persons", [])],
                                     [tuple(b) for b in row.get("ignore", [])]))
    return images


def score_image(detections: list[tuple[float, Box]], truth: TruthImage,
                min_iou: float = 0.5) -> Tally:
    """Tally of one image; `detections` are (confidence, box) pairs."""
    matched = [False] * len(truth.persons)
    hits = false = 0
    for _, box in sorted(detections, key=lambda d: -d[0]):
        best, best_iou = -1, min_iou
        for i, person in enumerate(truth.persons):
            overlap = iou(box, person)
            if not matched[i] and overlap >= best_iou:
                best, best_iou = i, overlap
        if best >= 0:
            matched[best] = True
            hits += 1
        elif not any(inside_fraction(box, region) >= 0.5 for region in truth.ignore):
            false += 1
    return Tally(1, len(truth.persons), hits, false, [false])
