"""Accuracy of the entry-point pipelines on the rendered facades (samples/facades).

    python benchmarks/entry_points.py

For each pipeline (the report's `entry-points-paper` and aerovis's `entry-points`): calibrate
on the Type-1 picture (0.22 m2 at 1 m) with that pipeline, run it on every facade at its true
distance, and match detections to the truth (a detection's box centre inside a truth outline).
Prints recall, window/hole accuracy, mean absolute area error (facing the wall and turned),
false detections, and the error the report's linear formula (PPM' = PPM * DC / D'C) gives on
the same detections. The report measured 12.8 % mean area error.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from aerovis.calibrate import calibrate_from_reference, read_image
from aerovis.distance import constant_distance
from aerovis.frame import Detection, Frame
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
TRUTH = SAMPLES / "facades" / "truth.jsonl"
CALIBRATION_FILE = "facades/calibration-type1-1m.jpg"
REFERENCE_AREA_M2, REFERENCE_DISTANCE_M = 0.22, 1.0


@dataclass
class Score:
    """Counts and errors over the facade set for one pipeline."""

    objects: int = 0
    found: int = 0
    labelled_right: int = 0
    false_detections: int = 0
    area_errors: dict[str, list[float]] = field(default_factory=lambda: {"facing": [],
                                                                         "turned": []})
    linear_errors: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        def mean(values: list[float]) -> float | None:
            return round(100 * statistics.fmean(values), 2) if values else None

        return {
            "recall_pct": round(100 * self.found / self.objects, 1),
            "classification_pct": round(100 * self.labelled_right / max(self.found, 1), 1),
            "area_error_facing_pct": mean(self.area_errors["facing"]),
            "area_error_turned_pct": mean(self.area_errors["turned"]),
            "area_error_linear_formula_pct": mean(self.linear_errors),
            "false_detections": self.false_detections,
            "found": f"{self.found}/{self.objects}",
        }


def match(detections: list[Detection], objects: list[dict[str, Any]]) -> list[tuple[int, int]]:
    """(detection, truth) index pairs: a box centre inside an outline, each used once."""
    pairs, used = [], set()
    for d_index, detection in enumerate(detections):
        x, y, w, h = detection.bbox
        centre = (x + w / 2.0, y + h / 2.0)
        for o_index, obj in enumerate(objects):
            outline = np.array(obj["polygon"], np.float32)
            if o_index not in used and cv2.pointPolygonTest(outline, centre, False) >= 0:
                pairs.append((d_index, o_index))
                used.add(o_index)
                break
    return pairs


def evaluate(pipeline: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    spec = load_pipeline_file(resolve_pipeline(pipeline))
    reference = calibrate_from_reference(SAMPLES / CALIBRATION_FILE, REFERENCE_AREA_M2,
                                         REFERENCE_DISTANCE_M, spec)
    spec = load_pipeline_file(resolve_pipeline(pipeline), calibration=reference.calibration)
    f_px = reference.calibration.fx_px
    ppm_at_reference = reference.reference.area_px / REFERENCE_AREA_M2  # the report's PPM
    score = Score()
    for row in rows:
        if row["file"] == CALIBRATION_FILE:
            continue
        runner = PipelineRunner(spec, distance_of=constant_distance(row["distance_m"]))
        image = read_image(SAMPLES / row["file"])
        detections = runner.process(Frame(row["file"], 0, None, image))
        pairs = match(detections, row["objects"])
        score.objects += len(row["objects"])
        score.found += len(pairs)
        score.false_detections += len(detections) - len(pairs)
        pose = "facing" if row["yaw_deg"] == 0 else "turned"
        for d_index, o_index in pairs:
            detection, obj = detections[d_index], row["objects"][o_index]
            score.labelled_right += detection.label == obj["label"]
            # The pipeline's own metric_area where it has one, else the pinhole formula.
            area_m2 = detection.extra.get("area_m2")
            if area_m2 is None:
                area_m2 = detection.area_px * (row["distance_m"] / f_px) ** 2
            score.area_errors[pose].append(abs(area_m2 - obj["area_m2"]) / obj["area_m2"])
            linear_ppm = ppm_at_reference * REFERENCE_DISTANCE_M / row["distance_m"]
            linear_m2 = detection.area_px / linear_ppm
            score.linear_errors.append(abs(linear_m2 - obj["area_m2"]) / obj["area_m2"])
    return {"pipeline": pipeline, "focal_px": round(f_px, 1), **score.summary()}


def main() -> None:
    rows = [json.loads(line) for line in TRUTH.read_text().splitlines()]
    print(f"{len(rows) - 1} facade pictures, truth focal length {rows[0]['f_px']} px")
    for pipeline in ("entry-points-paper", "entry-points"):
        print(json.dumps(evaluate(pipeline, rows)))


if __name__ == "__main__":
    main()
