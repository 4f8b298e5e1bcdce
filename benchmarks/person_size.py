"""Recall of YOLOX-Nano against a person's height at the network input.

    python benchmarks/person_size.py [--sizes 12,16,20,24,32,40,48,64,96] [--drone-kinds]

Slicing sizes its slices so that the smallest wanted person reaches a target height at the
network input; this measures which target that should be. Every truth person of
`../shared/photos/people/` (ground and drone views) is shown to the network at each height:
a 416x416 window of its own photo, centred on it and scaled so that its taller side is that
many input pixels (what lies outside the photo is the letterbox grey). A person counts as
found at a threshold when a detection above it overlaps the scaled truth box by IoU >= 0.5.
Ground people (245-365 px tall) are shrunk, so their truth scales exactly; drone people
(30-120 px) are mostly enlarged, which is what a slice does to them. `--drone-kinds` splits
the drone people by kind of view (DRONE_KINDS) at 0.4.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import cv2
import numpy as np

from aerovis.detectors.decoders import Candidate
from aerovis.detectors.scoring import iou, load_truth
from aerovis.detectors.store import find_model_file
from aerovis.pipeline.loader import load_pipeline_text
from aerovis.pipeline.runtime import PipelineRunner

REPO = Path(__file__).resolve().parents[1]
PEOPLE = REPO.parent / "shared" / "photos" / "people"
SHARED_YOLOX = REPO.parent / "shared" / "models" / "yolox-nano"
THRESHOLDS = (0.2, 0.3, 0.4, 0.5)
INPUT = 416
#: Kinds of drone view, by file-name prefix (see ../shared/photos/people/README.md).
DRONE_KINDS = {
    "auair_20190829": "nadir, car park",
    "auair_2019090": "oblique",
    "heridal": "nadir, sitting",
    "hituav": "thermal",
}
PIPELINE = """version: 1
name: size
stages:
  - dnn_detect: {profile: yolox-nano-coco, classes: [person], confidence: 0.05}
"""


def window(image: np.ndarray, box: tuple[float, ...], height: float) -> tuple[np.ndarray, tuple]:
    """The 416x416 input showing `box` with its taller side `height` px, and the scaled box."""
    scale = height / max(box[2], box[3])
    cx, cy = box[0] + box[2] / 2, box[1] + box[3] / 2
    x0, y0 = cx - INPUT / scale / 2, cy - INPUT / scale / 2
    # affine map: frame -> input, border filled with the letterbox grey
    matrix = np.array([[scale, 0, -x0 * scale], [0, scale, -y0 * scale]], np.float32)
    canvas = cv2.warpAffine(image, matrix, (INPUT, INPUT), flags=cv2.INTER_AREA
                            if scale < 1 else cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=(114, 114, 114))
    scaled = ((box[0] - x0) * scale, (box[1] - y0) * scale, box[2] * scale, box[3] * scale)
    return canvas, scaled


def best_score(found: list[Candidate], box: tuple) -> float:
    """The highest confidence of a detection overlapping `box` by IoU >= 0.5 (0 if none)."""
    return max([c.confidence for c in found if iou(c.box, box) >= 0.5], default=0.0)


def kind_of(file: str) -> str:
    """The kind of drone view of a photo, by its file name."""
    return next((k for prefix, k in DRONE_KINDS.items() if file.startswith(prefix)), "other")


def drone_kinds(stage: object, truth: list, sizes: list[int]) -> None:
    """Drone people found at 0.4 per kind of view and height at the input."""
    kinds = list(dict.fromkeys(DRONE_KINDS.values()))
    print("| height at input, px | " + " | ".join(kinds) + " |")
    print("|---|" + "---|" * len(kinds))
    for height in sizes:
        found = {k: [0, 0] for k in kinds}
        for t in (t for t in truth if t.view == "aerial"):
            image = cv2.imread(str(PEOPLE / t.file))
            for person in t.persons:
                canvas, box = window(image, person, height)
                counts = found[kind_of(t.file)]
                counts[0] += best_score(stage._detect(canvas, 0.05), box) > 0.4  # type: ignore
                counts[1] += 1
        print(f"| {height} | " + " | ".join(f"{a}/{n}" for a, n in found.values()) + " |",
              flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="12,16,20,24,32,40,48,64,96")
    parser.add_argument("--drone-kinds", action="store_true",
                        help="only the drone people, found at 0.4 per kind of view")
    args = parser.parse_args()
    if not (PEOPLE / "truth.jsonl").is_file():
        sys.exit(f"skipped: {PEOPLE} is absent (the real photos with person boxes)")
    if find_model_file("yolox_nano.onnx") is None and SHARED_YOLOX.is_dir():
        os.environ["AEROVIS_MODELS"] = str(SHARED_YOLOX)
    stage = PipelineRunner(load_pipeline_text(PIPELINE, "size.yaml", REPO)).spec.stages[0]
    sizes = [int(s) for s in args.sizes.split(",")]
    truth = [t for t in load_truth(PEOPLE / "truth.jsonl") if t.persons]
    if args.drone_kinds:
        drone_kinds(stage, truth, sizes)
        return
    print("| view | height at input, px | persons | " +
          " | ".join(f"recall at {t:g}" for t in THRESHOLDS) + " |")
    print("|---|---|---|" + "---|" * len(THRESHOLDS))
    for view in ("ground", "aerial"):
        images = [t for t in truth if t.view == view]
        for height in sizes:
            scores = []
            for t in images:
                image = cv2.imread(str(PEOPLE / t.file))
                for person in t.persons:
                    canvas, box = window(image, person, height)
                    scores.append(best_score(stage._detect(canvas, 0.05), box))
            cells = " | ".join(f"{np.mean([s > t for s in scores]):.0%}" for t in THRESHOLDS)
            print(f"| {view} | {height} | {len(scores)} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
