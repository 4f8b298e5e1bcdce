"""`dnn_detect` and `hog_detect`: people (and other objects) from a neural network or HOG.

dnn_detect: Inputs image. Outputs detections (with `confidence`), and the frame's `proceed`.
The network loads once (OpenCV's DNN module, or onnxruntime for ONNX models). Per frame it
runs on the whole frame, and with slicing (`slice_px`, `min_person_px` or `tiles`) also on
overlapping slices whose detections are mapped back and merged across slice borders: people
seen from the air are a few dozen pixels tall, too small once a whole frame is shrunk to
the input size. Within one pass, overlapping boxes are suppressed once, on the boxes as the
network gave them, and only then clipped to the frame.
Seed 001 keeps SSD-MobileNet detections above 0.2 of class `person` and raises "Proceed".
hog_detect: OpenCV's HOG + linear SVM people detector, the report's weaker alternative.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from pydantic import Field, model_validator

from aerovis.detectors.check import output_problem
from aerovis.detectors.decoders import DECODERS, Candidate
from aerovis.detectors.net import load_network
from aerovis.detectors.preprocess import prepare
from aerovis.detectors.profile import load_profile
from aerovis.detectors.slicing import (
    PERSON_INPUT_PX,
    Found,
    Rect,
    grid_slices,
    is_cut,
    merge,
    side_for_person,
    sized_slices,
)
from aerovis.errors import PipelineError
from aerovis.frame import Detection
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register


def tile_rects(width: int, height: int, cols: int, rows: int,
               overlap: float) -> list[tuple[int, int, int, int]]:
    """`cols` x `rows` tiles covering the frame, each overlapping its neighbours by `overlap`
    of its size."""
    return [(r.x, r.y, r.w, r.h) for r in grid_slices(width, height, cols, rows, overlap)]


def suppress(candidates: list[Candidate], iou: float) -> list[Candidate]:
    """Non-maximum suppression within each class, on the boxes as given (not clipped)."""
    kept: list[Candidate] = []
    for class_id in sorted({c.class_id for c in candidates}):
        group = [c for c in candidates if c.class_id == class_id]
        boxes = [[round(v) for v in c.box] for c in group]
        indices = cv2.dnn.NMSBoxes(boxes, [c.confidence for c in group], 0.0, iou)
        kept.extend(group[int(i)] for i in np.array(indices).ravel())
    return sorted(kept, key=lambda c: -c.confidence)


def to_detection(candidate: Candidate, label: str, width: int, height: int) -> Detection:
    """A candidate as a detection, its box clipped to the frame."""
    x, y, w, h = candidate.box
    x0, y0 = max(0, round(x)), max(0, round(y))
    x1, y1 = min(width, round(x + w)), min(height, round(y + h))
    return Detection(label=label, bbox=(x0, y0, x1 - x0, y1 - y0),
                     center=((x0 + x1) / 2, (y0 + y1) / 2), area_px=float((x1 - x0) * (y1 - y0)),
                     extra={"confidence": candidate.confidence})


class DnnDetectParams(Params):
    profile: str = Field(description="model profile: a shipped name (aerovis models) or a file")
    model: str | None = Field(None, description="weights file, overriding the profile's")
    config: str | None = Field(None, description="config file, overriding the profile's")
    backend: Literal["auto", "opencv", "onnxruntime"] = Field(
        "auto", description="who runs the network: onnxruntime (ONNX models only; pip install "
        "'aerovis[onnxruntime]'), OpenCV's DNN module, or auto: onnxruntime for an ONNX model "
        "when it is installed, else OpenCV")
    classes: list[str] | None = Field(None, description="keep only these classes (null: all)")
    confidence: float = Field(0.5, ge=0, lt=1, description="keep detections above this")
    nms_iou: float = Field(0.45, gt=0, le=1, description="overlap above which boxes merge")
    tiles: str = Field("1x1", pattern=r"^[1-9]\d?x[1-9]\d?$",
                       description="COLUMNSxROWS of overlapping slices, e.g. 3x3")
    slice_px: int | None = Field(None, ge=32, description="side of square slices, px")
    min_person_px: int | None = Field(
        None, ge=4, le=2000, description="size the slices so people this tall, px, reach "
        "person_input_px at the network input (instead of slice_px)")
    person_input_px: int | None = Field(
        None, ge=8, le=416, description=f"with min_person_px: the height, px at the network "
        f"input, a min_person_px person is brought to (default {PERSON_INPUT_PX}; larger finds "
        "more small people, with more slices and more false persons: 48 found 87 % instead of "
        "75 % of 30-50 px pedestrians, at twice the passes)")
    overlap: float = Field(0.2, ge=0, lt=0.9, description="slice overlap, fraction of a slice")
    whole_frame: bool = Field(True, description="with slices, also run on the whole frame")
    slices_when: Literal["always", "nothing_found"] = Field(
        "always", description="run the slices on every frame, or only where the whole-frame "
        "pass found nothing")
    merge: Literal["ios", "iou"] = Field(
        "ios", description="how boxes of different passes are matched: intersection over the "
        "smaller box, or over the union")
    merge_threshold: float = Field(0.6, gt=0, le=1,
                                   description="overlap above which boxes of passes merge")
    min_box_px: int = Field(0, ge=0, description="drop boxes whose larger side is below this, px")
    proceed: bool = Field(True, description="set the frame's `proceed` when anything is found")

    @model_validator(mode="after")
    def _one_way_to_slice(self) -> DnnDetectParams:
        ways = [self.tiles != "1x1", self.slice_px is not None, self.min_person_px is not None]
        if sum(ways) > 1:
            raise ValueError("give one of tiles, slice_px and min_person_px")
        if self.person_input_px is not None and self.min_person_px is None:
            raise ValueError("person_input_px needs min_person_px")
        return self

    def grid(self) -> tuple[int, int]:
        """(columns, rows) of the tiles."""
        cols, rows = self.tiles.split("x")
        return int(cols), int(rows)

    @property
    def sliced(self) -> bool:
        return self.tiles != "1x1" or self.slice_px is not None or self.min_person_px is not None


@register
class DnnDetect(Stage):
    name = "dnn_detect"
    summary = ("Objects from a Caffe, Darknet, ONNX or TensorFlow detector (model profile), "
               "on the whole frame and optionally on overlapping slices.")
    Params = DnnDetectParams
    reads = ("image",)
    writes = ("detections",)

    def __init__(self, params: DnnDetectParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self.profile = load_profile(params.profile, setup.base_dir)
        names = self.profile.classes
        unknown = [c for c in params.classes or [] if c not in names]
        if unknown:
            raise PipelineError(f"class {unknown[0]!r} is not one of {self.profile.name}'s",
                                f"its classes: {', '.join(n for n in names if n != 'background')}")
        self._wanted = None if params.classes is None else \
            {i for i, n in enumerate(names) if n in params.classes}
        self._net = load_network(self.profile, setup.base_dir, params.model, params.config,
                                 params.backend)
        self._decode = DECODERS[self.profile.decoder]
        self._check_outputs()

    def labels_emitted(self) -> frozenset[str]:
        return frozenset(self.params.classes or self.profile.classes)

    def _check_outputs(self) -> None:
        """One forward pass on a blank image, so that a model whose outputs the decoder does
        not understand is refused before any frame is read."""
        problem = output_problem(self._net, self.profile)
        if problem is not None:
            raise PipelineError(
                f"{self.profile.name}: {problem}",
                "set the profile's `decoder` to ssd, yolo, yolov5, yolov8 or yolox to match "
                "the model" if "decoder" in problem else None,
            )

    def _detect(self, image: np.ndarray, threshold: float) -> list[Candidate]:
        """One pass: the wanted classes' candidates in `image`'s pixels, suppressed once."""
        prepared = prepare(image, self.profile)
        outputs = self._net.run(prepared.blob)
        covers = (round(prepared.covers[0]), round(prepared.covers[1]))
        found = [c for c in self._decode(outputs, covers, self.profile.input_size, threshold)
                 if self._wanted is None or c.class_id in self._wanted]
        return suppress(found, self.params.nms_iou)

    def slices(self, width: int, height: int) -> list[Rect]:
        """The slices of a `width` x `height` frame (none without slicing)."""
        p: DnnDetectParams = self.params
        if p.tiles != "1x1":
            return grid_slices(width, height, *p.grid(), p.overlap)
        if p.slice_px is not None:
            if p.slice_px > max(width, height):
                raise PipelineError(
                    f"dnn_detect: slice_px {p.slice_px} is larger than the {width}x{height} "
                    "frame", f"use a slice_px of at most {max(width, height)}, min_person_px "
                    "(which adapts to the frame), or no slicing")
            return sized_slices(width, height, p.slice_px, p.overlap)
        if p.min_person_px is not None:
            side = min(side_for_person(p.min_person_px, self.profile.input_size,
                                       p.person_input_px or PERSON_INPUT_PX), width, height)
            return sized_slices(width, height, side, p.overlap)
        return []

    def passes(self, image: np.ndarray, threshold: float) -> tuple[list[Found], list[Found]]:
        """What the whole-frame pass and the slices find above `threshold`, in frame pixels.

        The slices are skipped (an empty list) when `slices_when` is `nothing_found` and the
        whole-frame pass found something."""
        p: DnnDetectParams = self.params
        height, width = image.shape[:2]
        whole: list[Found] = []
        if not p.sliced or p.whole_frame:
            whole = [Found(c, False) for c in self._detect(image, threshold)]
        parts: list[Found] = []
        if p.sliced and not (p.slices_when == "nothing_found" and whole):
            for rect in self.slices(width, height):
                part = image[rect.y:rect.y + rect.h, rect.x:rect.x + rect.w]
                for c in self._detect(part, threshold):
                    box = (c.box[0] + rect.x, c.box[1] + rect.y, c.box[2], c.box[3])
                    parts.append(Found(Candidate(c.class_id, c.confidence, box),
                                       is_cut(box, rect)))
        return whole, parts

    def combine(self, found: list[Found], width: int, height: int) -> list[Detection]:
        """The detections of a frame from what its passes found: merged across passes (when
        sliced), clipped to the frame, boxes under `min_box_px` dropped."""
        p: DnnDetectParams = self.params
        candidates = merge(found, p.merge, p.merge_threshold) if p.sliced \
            else [f.candidate for f in found]
        names = self.profile.classes
        detections = []
        for candidate in candidates:
            label = names[candidate.class_id] if candidate.class_id < len(names) \
                else str(candidate.class_id)
            detection = to_detection(candidate, label, width, height)
            w, h = detection.bbox[2:]
            if w > 0 and h > 0 and max(w, h) >= p.min_box_px:
                detections.append(detection)
        return detections

    def process(self, ctx: FrameContext) -> None:
        p: DnnDetectParams = self.params
        height, width = ctx.image.shape[:2]
        whole, parts = self.passes(ctx.image, p.confidence)
        ctx.detections.extend(self.combine(whole + parts, width, height))
        if p.proceed:
            ctx.fields["proceed"] = bool(ctx.detections)


class HogDetectParams(Params):
    confidence: float = Field(0.0, description="keep detections whose SVM score is above this")
    upscale: float = Field(1.0, ge=1, le=4, description="enlarge the frame by this before "
                           "detecting: the detector's window is 64x128 px, so people shorter "
                           "than 128 px are found only in an enlarged frame")
    win_stride_px: int = Field(8, ge=1, le=64, description="window step, px")
    padding_px: int = Field(8, ge=0, le=64, description="padding around each window, px")
    scale: float = Field(1.05, gt=1, le=2, description="image pyramid scale step")
    nms_iou: float = Field(0.45, gt=0, le=1, description="overlap above which boxes merge")
    proceed: bool = Field(True, description="set the frame's `proceed` when anyone is found")


@register
class HogDetect(Stage):
    name = "hog_detect"
    summary = "People from OpenCV's HOG + linear SVM detector (no model file needed)."
    Params = HogDetectParams
    reads = ("image",)
    writes = ("detections",)

    def __init__(self, params: HogDetectParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._hog = cv2.HOGDescriptor()
        self._hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())

    def labels_emitted(self) -> frozenset[str]:
        return frozenset({"person"})

    def process(self, ctx: FrameContext) -> None:
        p: HogDetectParams = self.params
        image = ctx.image
        if p.upscale > 1:
            image = cv2.resize(image, None, fx=p.upscale, fy=p.upscale,
                               interpolation=cv2.INTER_LINEAR)
        window_w, window_h = self._hog.winSize
        if image.shape[1] < window_w or image.shape[0] < window_h:
            # OpenCV's detectMultiScale crashes the process on frames smaller than its window
            # (4.14), and finds nobody there anyway.
            ctx.warnings.append(f"frame smaller than HOG's {window_w}x{window_h} window: "
                                "no people searched")
            if p.proceed:
                ctx.fields["proceed"] = False
            return
        rects, weights = self._hog.detectMultiScale(
            image, winStride=(p.win_stride_px, p.win_stride_px),
            padding=(p.padding_px, p.padding_px), scale=p.scale)
        candidates = [Candidate(0, float(w), tuple(float(v) / p.upscale for v in r))  # type: ignore[arg-type]
                      for r, w in zip(rects, np.ravel(weights), strict=True)
                      if float(w) > p.confidence]
        height, width = ctx.image.shape[:2]
        ctx.detections.extend(to_detection(c, "person", width, height)
                              for c in suppress(candidates, p.nms_iou))
        if p.proceed:
            ctx.fields["proceed"] = bool(ctx.detections)
