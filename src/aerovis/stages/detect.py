"""`dnn_detect` and `hog_detect`: people (and other objects) from a neural network or HOG.

dnn_detect: Inputs image. Outputs detections (with `confidence`), and the frame's `proceed`.
The network loads once; per frame it runs on the whole frame, or on overlapping tiles
(`tiles: [3, 3]`) whose detections are merged by non-maximum suppression: people seen from
the air are a few pixels tall, too small once a whole frame is shrunk to the input size.
Seed 001 keeps SSD-MobileNet detections above 0.2 of class `person` and raises "Proceed".

hog_detect: OpenCV's HOG + linear SVM people detector, the report's weaker alternative.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from aerovis.detectors.decoders import DECODERS, Candidate, OutputMismatch
from aerovis.detectors.net import forward, load_net
from aerovis.detectors.profile import load_profile
from aerovis.errors import PipelineError
from aerovis.frame import Detection
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register


def tile_rects(width: int, height: int, cols: int, rows: int,
               overlap: float) -> list[tuple[int, int, int, int]]:
    """`cols` x `rows` tiles covering the frame, each overlapping its neighbours by `overlap`
    of its size."""
    tile_w = width / (cols - (cols - 1) * overlap)
    tile_h = height / (rows - (rows - 1) * overlap)
    rects = []
    for row in range(rows):
        for col in range(cols):
            x = round(col * tile_w * (1 - overlap))
            y = round(row * tile_h * (1 - overlap))
            rects.append((x, y, min(width, round(x + tile_w)) - x,
                          min(height, round(y + tile_h)) - y))
    return rects


def suppress(candidates: list[Candidate], iou: float) -> list[Candidate]:
    """Non-maximum suppression within each class."""
    kept: list[Candidate] = []
    for class_id in sorted({c.class_id for c in candidates}):
        group = [c for c in candidates if c.class_id == class_id]
        boxes = [[round(v) for v in c.box] for c in group]
        indices = cv2.dnn.NMSBoxes(boxes, [c.confidence for c in group], 0.0, iou)
        kept.extend(group[int(i)] for i in np.array(indices).ravel())
    return sorted(kept, key=lambda c: -c.confidence)


def to_detection(candidate: Candidate, label: str, width: int, height: int) -> Detection:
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
    classes: list[str] | None = Field(None, description="keep only these classes (null: all)")
    confidence: float = Field(0.5, ge=0, lt=1, description="keep detections above this")
    nms_iou: float = Field(0.45, gt=0, le=1, description="overlap above which boxes merge")
    tiles: str = Field("1x1", pattern=r"^[1-9]\d?x[1-9]\d?$",
                       description="COLUMNSxROWS of overlapping tiles, e.g. 3x3")
    overlap: float = Field(0.2, ge=0, lt=0.9, description="tile overlap, fraction of a tile")
    proceed: bool = Field(True, description="set the frame's `proceed` when anything is found")

    def grid(self) -> tuple[int, int]:
        """(columns, rows) of the tiles."""
        cols, rows = self.tiles.split("x")
        return int(cols), int(rows)


@register
class DnnDetect(Stage):
    name = "dnn_detect"
    summary = "Objects from a Caffe, Darknet, ONNX or TensorFlow detector (model profile)."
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
        self._net = load_net(self.profile, setup.base_dir, params.model, params.config)
        self._decode = DECODERS[self.profile.decoder]
        self._check_outputs()

    def labels_emitted(self) -> frozenset[str]:
        return frozenset(self.params.classes or self.profile.classes)

    def _check_outputs(self) -> None:
        """One forward pass on a blank image, so that a model whose outputs the decoder does
        not understand is refused before any frame is read."""
        width, height = self.profile.input_size
        blank = np.zeros((height, width, 3), np.uint8)
        try:
            self._decode(forward(self._net, blank, self.profile), (width, height),
                         (width, height), 1.0)
        except OutputMismatch as exc:
            raise PipelineError(
                f"{self.profile.name}: the {self.profile.decoder} decoder does not understand "
                f"this model's outputs: {exc}",
                "set the profile's `decoder` to ssd, yolo, yolov5 or yolov8 to match the model",
            ) from None
        except cv2.error as exc:
            raise PipelineError(f"{self.profile.name}: the network fails on a test input: "
                                f"{str(exc).strip().splitlines()[-1]}") from None

    def process(self, ctx: FrameContext) -> None:
        p: DnnDetectParams = self.params
        height, width = ctx.image.shape[:2]
        candidates: list[Candidate] = []
        for x, y, w, h in tile_rects(width, height, *p.grid(), p.overlap):
            outputs = forward(self._net, ctx.image[y:y + h, x:x + w], self.profile)
            for found in self._decode(outputs, (w, h), self.profile.input_size, p.confidence):
                if self._wanted is None or found.class_id in self._wanted:
                    bx, by, bw, bh = found.box
                    candidates.append(Candidate(found.class_id, found.confidence,
                                                (bx + x, by + y, bw, bh)))
        names = self.profile.classes
        found_now = [to_detection(c, names[c.class_id] if c.class_id < len(names)
                                  else str(c.class_id), width, height)
                     for c in suppress(candidates, p.nms_iou)]
        ctx.detections.extend(d for d in found_now if d.bbox[2] > 0 and d.bbox[3] > 0)
        if p.proceed:
            ctx.fields["proceed"] = bool(ctx.detections)


class HogDetectParams(Params):
    confidence: float = Field(0.0, description="keep detections whose SVM score is above this")
    win_stride_px: int = Field(8, ge=1, le=64, description="window step, px")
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
        stride = (p.win_stride_px, p.win_stride_px)
        rects, weights = self._hog.detectMultiScale(ctx.image, winStride=stride,
                                                    padding=(8, 8), scale=p.scale)
        candidates = [Candidate(0, float(w), tuple(float(v) for v in r))  # type: ignore[arg-type]
                      for r, w in zip(rects, np.ravel(weights), strict=True)
                      if float(w) > p.confidence]
        height, width = ctx.image.shape[:2]
        ctx.detections.extend(to_detection(c, "person", width, height)
                              for c in suppress(candidates, p.nms_iou))
        if p.proceed:
            ctx.fields["proceed"] = bool(ctx.detections)
