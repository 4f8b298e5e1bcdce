"""Recall, precision and false persons of the person pipelines on real photos, and their speed.

    python benchmarks/person_accuracy.py [--speed-frames 5] [--skip-speed] [--skip-accuracy]
                                         [--aerial-variants]

Accuracy: every shipped person pipeline on `../shared/photos/people/` (ground photos, drone
views with people 30-120 px, pictures without people), at several thresholds: a
precision-recall curve per view. A detection is a hit at IoU >= 0.5 with an unmatched truth
person; one that matches nobody but lies at least half inside an `ignore` box counts neither
way (aerovis/detectors/scoring.py). Also the highest person score each pipeline gives a flat
single-colour frame (6x6x6 colours): a threshold at or below it makes a lens cap a person.

Speed: frames/s at 640x360 and 1920x1080 (a photo resized) for each pipeline and backend,
next to a bare loop doing the same passes (blob + forward of each slice, no decoding or
merging) with the same network on the same frames in the same run; the ratio is what to
compare across machines. `--aerial-variants` also times `person-aerial` on onnxruntime with
other slice sizes (AERIAL_VARIANTS), with the passes each takes a frame. YOLOX-Nano is read
from AEROVIS_MODELS, the cache, or ../shared/models/yolox-nano/.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from aerovis.detectors.net import onnxruntime_available
from aerovis.detectors.preprocess import prepare
from aerovis.detectors.scoring import Tally, load_truth, score_image
from aerovis.detectors.store import find_model_file
from aerovis.frame import Frame
from aerovis.pipeline.loader import load_pipeline_text
from aerovis.pipeline.runtime import PipelineRunner

REPO = Path(__file__).resolve().parents[1]
PEOPLE = REPO.parent / "shared" / "photos" / "people"
SHARED_YOLOX = REPO.parent / "shared" / "models" / "yolox-nano"
VIEWS = ("ground", "aerial", "none")

#: Thresholds per pipeline (HOG's are SVM margins, not probabilities).
CURVES: dict[str, list[float]] = {
    "person": [0.2, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6],
    "person-yolox": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
    "person-aerial": [0.2, 0.3, 0.4, 0.5, 0.6],
    "person-hog": [0.0, 0.25, 0.5, 1.0],
}


#: person-aerial's slicing options timed by --aerial-variants.
AERIAL_VARIANTS: dict[str, dict[str, int]] = {
    "shipped": {},
    "person_input_px: 48": {"person_input_px": 48},
    "min_person_px: 60": {"min_person_px": 60},
}


def pipeline_document(name: str, threshold: float | None = None,
                      backend: str | None = None,
                      options: dict[str, Any] | None = None) -> dict[str, Any]:
    """A shipped pipeline's YAML, with its detector's threshold, backend or other options
    replaced."""
    document = yaml.safe_load((REPO / "pipelines" / f"{name}.yaml").read_text())
    for stage in document["stages"]:
        (kind, params), = stage.items()
        if kind in ("dnn_detect", "hog_detect"):
            if threshold is not None:
                params["confidence"] = threshold
            if backend is not None and kind == "dnn_detect":
                params["backend"] = backend
            params.update(options or {})
    return document


def runner_for(name: str, threshold: float | None = None, backend: str | None = None,
               options: dict[str, Any] | None = None) -> PipelineRunner:
    text = yaml.safe_dump(pipeline_document(name, threshold, backend, options))
    return PipelineRunner(load_pipeline_text(text, f"{name}.yaml", REPO / "pipelines"))


def detections(runner: PipelineRunner, image: np.ndarray) -> list[tuple[float, tuple]]:
    result = runner.process_frame(Frame("bench", 0, None, image))
    return [(d.extra.get("confidence", 0.0), d.bbox) for d in result.detections]


def curve(name: str, images: dict[str, np.ndarray], truth: list) -> list[dict[str, Any]]:
    """Per threshold, the tally of each view."""
    thresholds = CURVES[name]
    sliced = name == "person-aerial"  # merging depends on the threshold: rerun each
    rows = []
    found_low = None
    if not sliced:
        low = runner_for(name, thresholds[0] - 1e-6 if name != "person-hog" else -10.0)
        found_low = {t.file: detections(low, images[t.file]) for t in truth}
    for threshold in thresholds:
        if sliced:
            runner = runner_for(name, threshold)
            found = {t.file: detections(runner, images[t.file]) for t in truth}
        else:
            found = {f: [d for d in ds if d[0] > threshold] for f, ds in found_low.items()}
        tallies = {view: Tally() for view in VIEWS}
        for t in truth:
            tallies[t.view].add(score_image(found[t.file], t))
        rows.append({"threshold": threshold, **tallies})
    return rows


def flat_score(name: str) -> float:
    """The highest person score over flat frames of 216 colours (0 when none is found)."""
    runner = runner_for(name, 0.01 if name != "person-hog" else -10.0)
    best = 0.0
    levels = range(0, 256, 51)
    for colour in itertools.product(levels, levels, levels):
        frame = np.full((240, 320, 3), colour, np.uint8)
        best = max([best] + [c for c, _ in detections(runner, frame)])
    return best


def print_curves(name: str, rows: list[dict[str, Any]], flat: float) -> None:
    print(f"\n{name} (highest score on a flat frame: {flat:.3f})")
    print("| threshold | ground recall / precision | drone recall / precision "
          "| false persons per picture without people |")
    print("|---|---|---|---|")
    for row in rows:
        g, a, n = row["ground"], row["aerial"], row["none"]
        print(f"| {row['threshold']:g} | {g.recall:.1%} ({g.hits}/{g.persons}) / "
              f"{g.precision:.1%} | {a.recall:.1%} ({a.hits}/{a.persons}) / {a.precision:.1%} "
              f"| {n.false_per_image:.2f} ({n.false} in {n.images}) |")


def rate(work: Callable[[np.ndarray], object], frames: list[np.ndarray]) -> float:
    work(frames[0])  # warm-up
    started = time.perf_counter()
    for image in frames:
        work(image)
    return len(frames) / (time.perf_counter() - started)


def bare_loop(runner: PipelineRunner) -> Callable[[np.ndarray], object]:
    """The same forward passes as the pipeline's detector, without decoding or merging."""
    stage = runner.spec.stages[0]
    if stage.name == "hog_detect":
        hog = cv2.HOGDescriptor()
        hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
        p = stage.params
        return lambda image: hog.detectMultiScale(
            cv2.resize(image, None, fx=p.upscale, fy=p.upscale) if p.upscale > 1 else image,
            winStride=(p.win_stride_px,) * 2, padding=(p.padding_px,) * 2, scale=p.scale)
    net, profile = stage._net, stage.profile  # type: ignore[attr-defined]

    def passes(image: np.ndarray) -> None:
        height, width = image.shape[:2]
        parts = [image] if (not stage.params.sliced or stage.params.whole_frame) else []
        parts += [image[r.y:r.y + r.h, r.x:r.x + r.w] for r in stage.slices(width, height)]
        for part in parts:
            net.run(prepare(part, profile).blob)
    return passes


def speed(names: list[str], frame_count: int, photo: np.ndarray) -> None:
    print("\nload average (1, 5, 15 min) before: " +
          ", ".join(f"{v:.1f}" for v in os.getloadavg()))
    print("\n| pipeline | backend | 640x360 frames/s (bare, ratio) | 1920x1080 frames/s "
          "(bare, ratio) |")
    print("|---|---|---|---|")
    sizes = ((640, 360), (1920, 1080))
    frames = {s: [cv2.resize(np.roll(photo, 37 * i, axis=1), s) for i in range(frame_count)]
              for s in sizes}
    for name in names:
        backends = ["opencv", "onnxruntime"] if name in ("person-yolox", "person-aerial") \
            else [None]
        for backend in backends:
            if backend == "onnxruntime" and not onnxruntime_available():
                print(f"| {name} | onnxruntime | not installed | |")
                continue
            runner = runner_for(name, backend=backend)
            cells = []
            for size in sizes:
                fps = rate(lambda im, r=runner: r.process(Frame("b", 0, None, im)), frames[size])
                bare = rate(bare_loop(runner), frames[size])
                cells.append(f"{fps:.1f} ({bare:.1f}, {fps / bare:.2f})")
            print(f"| {name} | {backend or 'opencv'} | {cells[0]} | {cells[1]} |", flush=True)
    print("\nload average after: " + ", ".join(f"{v:.1f}" for v in os.getloadavg()))


def aerial_variants(frame_count: int, photo: np.ndarray) -> None:
    """frames/s of person-aerial's slicing variants on onnxruntime, with their passes."""
    print("\n| person-aerial on onnxruntime | 640x360 passes, frames/s (bare) "
          "| 1920x1080 passes, frames/s (bare) |")
    print("|---|---|---|")
    sizes = ((640, 360), (1920, 1080))
    frames = {s: [cv2.resize(np.roll(photo, 37 * i, axis=1), s) for i in range(frame_count)]
              for s in sizes}
    for label, options in AERIAL_VARIANTS.items():
        runner = runner_for("person-aerial", backend="onnxruntime", options=options)
        stage = runner.spec.stages[0]
        cells = []
        for size in sizes:
            passes = 1 + len(stage.slices(*size))  # type: ignore[attr-defined]
            fps = rate(lambda im, r=runner: r.process(Frame("b", 0, None, im)), frames[size])
            bare = rate(bare_loop(runner), frames[size])
            cells.append(f"{passes}, {fps:.1f} ({bare:.1f})")
        print(f"| {label} | {cells[0]} | {cells[1]} |", flush=True)
    print("\nload average after: " + ", ".join(f"{v:.1f}" for v in os.getloadavg()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed-frames", type=int, default=5)
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument("--aerial-variants", action="store_true",
                        help="also time person-aerial with other slice sizes (onnxruntime)")
    args = parser.parse_args()
    if not (PEOPLE / "truth.jsonl").is_file():
        sys.exit(f"skipped: {PEOPLE} is absent (the real photos with person boxes)")
    if find_model_file("yolox_nano.onnx") is None and SHARED_YOLOX.is_dir():
        os.environ["AEROVIS_MODELS"] = ":".join(
            p for p in (os.environ.get("AEROVIS_MODELS", ""), str(SHARED_YOLOX)) if p)
    names = list(CURVES)
    if find_model_file("yolox_nano.onnx") is None:
        print("YOLOX-Nano not found (aerovis models fetch yolox-nano): person-yolox and "
              "person-aerial skipped")
        names = [n for n in names if "yolox" not in n and n != "person-aerial"]
    truth = load_truth(PEOPLE / "truth.jsonl")
    images = {t.file: cv2.imread(str(PEOPLE / t.file)) for t in truth}
    counts = ", ".join(f"{sum(t.view == v for t in truth)} {v} "
                       f"({sum(len(t.persons) for t in truth if t.view == v)} persons)"
                       for v in VIEWS)
    print(f"{os.cpu_count()} cores, OpenCV {cv2.__version__}, onnxruntime "
          f"{'installed' if onnxruntime_available() else 'not installed'}; "
          f"{len(truth)} photos: {counts}")
    if not args.skip_accuracy:
        for name in names:
            print_curves(name, curve(name, images, truth), flat_score(name))
    if not args.skip_speed:
        photo = images[next(t.file for t in truth if t.view == "aerial")]
        speed(names, args.speed_frames, photo)
        if args.aerial_variants and "person-aerial" in names and onnxruntime_available():
            aerial_variants(args.speed_frames, photo)


if __name__ == "__main__":
    main()
