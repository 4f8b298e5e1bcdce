"""Accuracy of the entry-point pipelines on rendered facades.

    python benchmarks/entry_points.py [--held-out-seed 2 --count 40]

For each pipeline (the report's `entry-points-paper` and aerovis's `entry-points`): calibrate
on the Type-1 picture (0.22 m2 at 1 m) with that pipeline, run it on every facade at its true
distance, and match detections to the truth (a detection's box centre inside a truth outline,
each truth object used once, so the second pane of a window is a false detection). Prints
recall, window/hole accuracy, mean absolute area error (facing the wall and turned), false
detections (and how many on bare walls), the median IoU of the box with the truth's outer
frame, the error the report's linear formula (PPM' = PPM * DC / D'C) gives on the same
detections, and recall and area error per field condition. The report measured 12.8 % mean
area error.

The shipped set (samples/facades) is the one the pipelines were developed on; the held-out
set is rendered on the fly from another seed, in a temporary folder, and never looked at
while choosing parameters.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import sys
import tempfile
from collections import defaultdict
from collections.abc import Callable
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
CALIBRATION_NAME = "calibration-type1-1m.jpg"
CALIBRATION_FILE = f"facades/{CALIBRATION_NAME}"
REFERENCE_AREA_M2, REFERENCE_DISTANCE_M = 0.22, 1.0
PIPELINES = ("entry-points-paper", "entry-points")


def _mean_pct(values: list[float]) -> float | None:
    return round(100 * statistics.fmean(values), 2) if values else None


@dataclass
class Tally:
    """Objects, matches and area errors over one group of pictures."""

    objects: int = 0
    found: int = 0
    false_detections: int = 0
    area_errors: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        return {
            "recall_pct": round(100 * self.found / self.objects, 1) if self.objects else None,
            "found": f"{self.found}/{self.objects}",
            "area_error_pct": _mean_pct(self.area_errors),
            "false_detections": self.false_detections,
        }


@dataclass
class Score:
    """Counts and errors over a facade set for one pipeline."""

    objects: int = 0
    found: int = 0
    labelled_right: int = 0
    false_detections: int = 0
    false_on_bare_walls: int = 0
    area_errors: dict[str, list[float]] = field(default_factory=lambda: {"facing": [],
                                                                         "turned": []})
    linear_errors: list[float] = field(default_factory=list)
    area_errors_by_label: dict[str, list[float]] = field(default_factory=lambda: {
        "window": [], "hole": []})
    box_ious: list[float] = field(default_factory=list)
    centre_errors_px: list[float] = field(default_factory=list)
    by_condition: dict[str, Tally] = field(default_factory=lambda: defaultdict(Tally))

    def summary(self) -> dict[str, Any]:
        return {
            "recall_pct": round(100 * self.found / self.objects, 1),
            "classification_pct": round(100 * self.labelled_right / max(self.found, 1), 1),
            "area_error_facing_pct": _mean_pct(self.area_errors["facing"]),
            "area_error_turned_pct": _mean_pct(self.area_errors["turned"]),
            "area_error_linear_formula_pct": _mean_pct(self.linear_errors),
            "area_error_windows_pct": _mean_pct(self.area_errors_by_label["window"]),
            "area_error_holes_pct": _mean_pct(self.area_errors_by_label["hole"]),
            "false_detections": self.false_detections,
            "false_on_bare_walls": self.false_on_bare_walls,
            "box_iou_median": round(statistics.median(self.box_ious), 3)
            if self.box_ious else None,
            "centre_error_median_px": round(statistics.median(self.centre_errors_px), 2)
            if self.centre_errors_px else None,
            "found": f"{self.found}/{self.objects}",
            "by_condition": {c: t.summary() for c, t in sorted(self.by_condition.items())},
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


def box_iou(a: list[int] | tuple[int, ...], b: list[int]) -> float:
    """Intersection over union of two [x, y, w, h] pixel boxes."""
    left, top = max(a[0], b[0]), max(a[1], b[1])
    right, bottom = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0, right - left) * max(0, bottom - top)
    return inter / float(a[2] * a[3] + b[2] * b[3] - inter)


def _calibration_row(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    return next((r for r in rows if r["file"].endswith(CALIBRATION_NAME)), None)


def evaluate(pipeline: str, rows: list[dict[str, Any]],
             root: Path | None = None) -> dict[str, Any]:
    """Score `pipeline` on truth rows of samples/render_facades.py.

    Row files are relative to `root` (default samples/, where the shipped set lives); give
    the parent of the folder passed to `render_facades` for a set rendered elsewhere. The
    pipeline is calibrated on the set's own Type-1 picture (the shipped one if the set has
    none).
    """
    root = SAMPLES if root is None else root
    reference_row = _calibration_row(rows)
    reference_path = root / reference_row["file"] if reference_row else SAMPLES / CALIBRATION_FILE
    spec = load_pipeline_file(resolve_pipeline(pipeline))
    reference = calibrate_from_reference(reference_path, REFERENCE_AREA_M2,
                                         REFERENCE_DISTANCE_M, spec)
    spec = load_pipeline_file(resolve_pipeline(pipeline), calibration=reference.calibration)
    f_px = reference.calibration.fx_px
    ppm_at_reference = reference.reference.area_px / REFERENCE_AREA_M2  # the report's PPM
    score = Score()
    for row in rows:
        if row is reference_row:
            continue
        runner = PipelineRunner(spec, distance_of=constant_distance(row["distance_m"]))
        image = read_image(root / row["file"])
        detections = runner.process(Frame(row["file"], 0, None, image))
        pairs = match(detections, row["objects"])
        condition = score.by_condition[row.get("condition", "normal")]
        for tally in (score, condition):
            tally.objects += len(row["objects"])
            tally.found += len(pairs)
            tally.false_detections += len(detections) - len(pairs)
        if not row["objects"]:
            score.false_on_bare_walls += len(detections)
        pose = "facing" if row["yaw_deg"] == 0 else "turned"
        for d_index, o_index in pairs:
            detection, obj = detections[d_index], row["objects"][o_index]
            score.labelled_right += detection.label == obj["label"]
            score.box_ious.append(box_iou(detection.bbox, obj["bbox"]))
            x, y, w, h = detection.bbox
            cx, cy = obj["bbox_center"]
            score.centre_errors_px.append(float(np.hypot(x + (w - 1) / 2 - cx,
                                                         y + (h - 1) / 2 - cy)))
            # The pipeline's own metric_area where it has one, else the pinhole formula.
            area_m2 = detection.extra.get("area_m2")
            if area_m2 is None:
                area_m2 = detection.area_px * (row["distance_m"] / f_px) ** 2
            error = abs(area_m2 - obj["area_m2"]) / obj["area_m2"]
            score.area_errors[pose].append(error)
            score.area_errors_by_label[obj["label"]].append(error)
            condition.area_errors.append(error)
            linear_ppm = ppm_at_reference * REFERENCE_DISTANCE_M / row["distance_m"]
            linear_m2 = detection.area_px / linear_ppm
            score.linear_errors.append(abs(linear_m2 - obj["area_m2"]) / obj["area_m2"])
    return {"pipeline": pipeline, "focal_px": round(f_px, 1), **score.summary()}


def read_truth(path: Path) -> list[dict[str, Any]]:
    """The rows of a truth.jsonl."""
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def render_held_out(folder: Path, seed: int, count: int,
                    keep: Callable[[Any], bool] | None = None) -> list[dict[str, Any]]:
    """Render `count` random facades from `seed` (those `keep` accepts, if given) into
    folder/facades with the sample script."""
    spec = importlib.util.spec_from_file_location("render_facades",
                                                  SAMPLES / "render_facades.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["render_facades"] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    return module.render_facades(folder / "facades", held_out_seed=seed, count=count,
                                 keep=keep)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--held-out-seed", type=int, default=2,
                        help="seed of the held-out set rendered on the fly (default 2)")
    parser.add_argument("--count", type=int, default=40, help="held-out facades (0: none)")
    parser.add_argument("--pipeline", action="append", help="pipelines to score (repeatable)")
    args = parser.parse_args(argv)
    pipelines = args.pipeline or PIPELINES
    rows = read_truth(TRUTH)
    print(f"shipped set: {len(rows) - 1} facade pictures, focal length {rows[0]['f_px']} px")
    for pipeline in pipelines:
        print(json.dumps(evaluate(pipeline, rows)))
    if args.count:
        with tempfile.TemporaryDirectory() as tmp:
            held_out = render_held_out(Path(tmp), args.held_out_seed, args.count)
            objects = sum(len(r["objects"]) for r in held_out
                          if r is not _calibration_row(held_out))
            print(f"held-out set (seed {args.held_out_seed}): {len(held_out) - 1} pictures, "
                  f"{objects} openings")
            for pipeline in pipelines:
                print(json.dumps(evaluate(pipeline, held_out, root=Path(tmp))))


if __name__ == "__main__":
    main()
