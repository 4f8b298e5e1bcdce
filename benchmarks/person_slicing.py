"""Slice settings of `person-aerial` compared on real drone photos and on a rendered set.

    python benchmarks/person_slicing.py [--settings whole,tiles3x3,px32,px40,px48,px64]
                                        [--min-box 8,27]

Each setting runs the network once per image at a low threshold; every threshold of the curve
then keeps the per-pass detections above it before merging, which is what a run at that
threshold gives (suppression within a pass is greedy by confidence, so it commutes with a
threshold). Views: `aerial` and `none` of `../shared/photos/people/`, and `rendered`: the 15
ground photos shrunk so that their people are 30, 40 and 50 px tall (the truth boxes scale
exactly) and pasted onto a real 1920x1080 drone frame without people, one frame per height.
`--min-box` also varies `min_box_px` (boxes whose taller side is shorter are dropped), from
the same passes.
The rendered people are upright pedestrians, not people seen from above: it checks small-person
recall on people the 14 drone photos do not contain, not the drone view itself.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from aerovis.detectors.scoring import Tally, TruthImage, load_truth, score_image
from aerovis.detectors.slicing import Found
from aerovis.detectors.store import find_model_file
from aerovis.pipeline.loader import load_pipeline_text
from aerovis.pipeline.runtime import PipelineRunner

REPO = Path(__file__).resolve().parents[1]
PEOPLE = REPO.parent / "shared" / "photos" / "people"
SHARED_YOLOX = REPO.parent / "shared" / "models" / "yolox-nano"
BACKGROUND = "auair_20190906150731_x_0003577.jpg"  # a 1920x1080 drone frame, nobody in it
RENDERED_HEIGHTS = (30, 40, 50)
THRESHOLDS = (0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6)
LOW = 0.1
SETTINGS = {
    "whole": {},
    "tiles3x3": {"tiles": "3x3"},
    "px32": {"min_person_px": 30, "person_input_px": 32},
    "px40": {"min_person_px": 30, "person_input_px": 40},
    "px48": {"min_person_px": 30, "person_input_px": 48},
    "px64": {"min_person_px": 30, "person_input_px": 64},
}


@dataclass(frozen=True, slots=True)
class Sample:
    """An image and its truth."""

    image: np.ndarray
    truth: TruthImage


def runner(setting: str) -> PipelineRunner:
    """`person-aerial` with the setting's slicing, at the low threshold."""
    document = yaml.safe_load((REPO / "pipelines" / "person-aerial.yaml").read_text())
    params = document["stages"][0]["dnn_detect"]
    for key in ("tiles", "slice_px", "min_person_px", "person_input_px"):
        params.pop(key, None)
    params.update(SETTINGS[setting], confidence=LOW)
    return PipelineRunner(load_pipeline_text(yaml.safe_dump(document), "s.yaml",
                                             REPO / "pipelines"))


def rendered(truth: list[TruthImage]) -> list[Sample]:
    """The ground photos shrunk to people `height` px tall on a drone frame, per height."""
    background = cv2.imread(str(PEOPLE / BACKGROUND))
    ground = [t for t in truth if t.view == "ground" and t.file.startswith("pennfudan")]
    rng = np.random.default_rng(14)
    samples = []
    for height in RENDERED_HEIGHTS:
        frame = background.copy()
        persons, ignore = [], []
        cols, rows = 5, 3
        cell_w, cell_h = frame.shape[1] // cols, frame.shape[0] // rows
        for i, t in enumerate(ground):
            photo = cv2.imread(str(PEOPLE / t.file))
            scale = height / float(np.median([p[3] for p in t.persons]))
            small = cv2.resize(photo, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            h, w = small.shape[:2]
            x = (i % cols) * cell_w + int(rng.integers(0, max(1, cell_w - w)))
            y = (i // cols) * cell_h + int(rng.integers(0, max(1, cell_h - h)))
            frame[y:y + h, x:x + w] = small
            persons += [(x + b[0] * scale, y + b[1] * scale, b[2] * scale, b[3] * scale)
                        for b in t.persons]
            ignore += [(x + b[0] * scale, y + b[1] * scale, b[2] * scale, b[3] * scale)
                       for b in t.ignore]
        samples.append(Sample(frame, TruthImage(f"rendered{height}", "rendered", persons,
                                                ignore)))
    return samples


Rows = dict[tuple[int, float], dict[str, Tally]]


def curve(setting: str, samples: list[Sample], min_boxes: list[int]) -> tuple[Rows, int]:
    """Per minimum box and threshold the tally of each view, and the passes per 1920x1080
    frame."""
    run = runner(setting)
    stage = run.spec.stages[0]
    slices_1080 = len(stage.slices(1920, 1080)) if stage.params.sliced else 0  # type: ignore
    passes = (1 if (not stage.params.sliced or stage.params.whole_frame) else 0) + slices_1080
    rows: Rows = {(m, t): {} for m in min_boxes for t in THRESHOLDS}
    params = stage.params
    for sample in samples:
        height, width = sample.image.shape[:2]
        whole, parts = stage.passes(sample.image, LOW)  # type: ignore[attr-defined]
        for min_box, threshold in rows:
            stage.params = params.model_copy(update={"min_box_px": min_box})
            kept = [f for f in whole + parts if f.candidate.confidence > threshold]
            found: list[Found] = kept
            if stage.params.slices_when == "nothing_found" and any(  # type: ignore
                    f.candidate.confidence > threshold for f in whole):
                found = [f for f in whole if f.candidate.confidence > threshold]
            detections = stage.combine(found, width, height)  # type: ignore[attr-defined]
            pairs = [(d.extra["confidence"], d.bbox) for d in detections]
            rows[min_box, threshold].setdefault(sample.truth.view, Tally()).add(
                score_image(pairs, sample.truth))
    return rows, passes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", default=",".join(SETTINGS))
    parser.add_argument("--min-box", default="8", help="min_box_px values, comma-separated")
    args = parser.parse_args()
    if not (PEOPLE / "truth.jsonl").is_file():
        sys.exit(f"skipped: {PEOPLE} is absent (the real photos with person boxes)")
    if find_model_file("yolox_nano.onnx") is None and SHARED_YOLOX.is_dir():
        os.environ["AEROVIS_MODELS"] = str(SHARED_YOLOX)
    truth = load_truth(PEOPLE / "truth.jsonl")
    samples = [Sample(cv2.imread(str(PEOPLE / t.file)), t) for t in truth
               if t.view in ("aerial", "none")] + rendered(truth)
    min_boxes = [int(m) for m in args.min_box.split(",")]
    print("| setting | passes at 1080p | min_box_px | threshold | drone recall / precision "
          "| false persons (none) | rendered recall / precision |")
    print("|---|---|---|---|---|---|---|")
    for setting in args.settings.split(","):
        rows, passes = curve(setting, samples, min_boxes)
        for (min_box, threshold), views in rows.items():
            a, n, r = views["aerial"], views["none"], views["rendered"]
            print(f"| {setting} | {passes} | {min_box} | {threshold:g} | {a.recall:.1%} ({a.hits}/"
                  f"{a.persons}) / {a.precision:.1%} | {n.false} in {n.images} | "
                  f"{r.recall:.1%} ({r.hits}/{r.persons}) / {r.precision:.1%} |", flush=True)


if __name__ == "__main__":
    main()
