"""CLEAR-MOT scores (MOTA, id switches) of `track` output against a rendered clip's truth,
computed with motmetrics: a detection matches a truth object when their boxes overlap with an
IoU of at least 0.5."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import motmetrics as mm
import numpy as np

MAX_IOU_DISTANCE = 0.5
OPTIONAL_BELOW = 0.5


@dataclass(frozen=True)
class MotScore:
    mota: float
    id_switches: int
    misses: int
    false_positives: int
    truth_objects: int
    frames: int


def iou_distances(truth: list[list[int]], found: list[list[int]]) -> np.ndarray:
    """1 - IoU of [x, y, w, h] boxes, NaN (no match allowed) beyond MAX_IOU_DISTANCE.
    (motmetrics' own iou_matrix uses an API NumPy 2 removed.)"""
    out = np.full((len(truth), len(found)), np.nan)
    for i, (ax, ay, aw, ah) in enumerate(truth):
        for j, (bx, by, bw, bh) in enumerate(found):
            iw = min(ax + aw, bx + bw) - max(ax, bx)
            ih = min(ay + ah, by + bh) - max(ay, by)
            inter = max(iw, 0) * max(ih, 0)
            distance = 1.0 - inter / (aw * ah + bw * bh - inter)
            if distance <= MAX_IOU_DISTANCE:
                out[i, j] = distance
    return out


def score(records: list[dict[str, Any]], truth: list[dict[str, Any]]) -> MotScore:
    """MOTA and id switches over every frame; detections without a reported id are left
    out (a track is reported after `min_hits` frames), so those frames count as misses.
    Objects less than half visible (behind the pillar, half out of the frame) are optional:
    a detection matching one is neither a hit nor a false positive, missing one is no miss."""
    frames = [r for r in records if "event" not in r]
    assert len(frames) == len(truth), (len(frames), len(truth))
    acc = mm.MOTAccumulator(auto_id=True)
    for record, row in zip(frames, truth, strict=True):
        tracked = [d for d in record["detections"] if d.get("track_id") is not None]
        optional = [o for o in row["objects"] if o["visible"] < OPTIONAL_BELOW]
        objects = [o for o in row["objects"] if o["visible"] >= OPTIONAL_BELOW]
        if optional and tracked:
            near = iou_distances([o["bbox"] for o in optional], [d["bbox"] for d in tracked])
            taken = {j for j in range(len(tracked)) if not np.isnan(near[:, j]).all()}
            tracked = [d for j, d in enumerate(tracked) if j not in taken]
        distances = iou_distances([o["bbox"] for o in objects], [d["bbox"] for d in tracked])
        acc.update([o["id"] for o in objects], [d["track_id"] for d in tracked], distances)
    summary = mm.metrics.create().compute(
        acc, metrics=["mota", "num_switches", "num_misses", "num_false_positives",
                      "num_objects"], name="clip")
    row = summary.iloc[0]
    return MotScore(float(row["mota"]), int(row["num_switches"]), int(row["num_misses"]),
                    int(row["num_false_positives"]), int(row["num_objects"]), len(frames))
