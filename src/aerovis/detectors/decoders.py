"""Turn a network's raw outputs into (class id, confidence, box) candidates in frame pixels.

- `ssd`: one [1, 1, N, 7] blob of [image, class, confidence, x0, y0, x1, y1], normalised
  (Caffe and TensorFlow SSDs through OpenCV's DetectionOutput layer).
- `yolo`: Darknet YOLO heads, rows of [cx, cy, w, h, objectness, class scores...] relative to
  the input; OpenCV already multiplies the class scores by the objectness.
- `yolov5`: an ONNX export with [1, N, 5 + C] rows in input pixels, objectness separate.
- `yolov8`: an ONNX export with [1, 4 + C, N] columns in input pixels, no objectness.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Candidate:
    class_id: int
    confidence: float
    box: tuple[float, float, float, float]  # x, y, w, h in frame pixels


class OutputMismatch(ValueError):
    """The network's outputs are not what the decoder reads."""


Decoder = Callable[[Sequence[np.ndarray], tuple[int, int], tuple[int, int], float],
                   list[Candidate]]


def decode_ssd(outputs: Sequence[np.ndarray], frame_size: tuple[int, int],
               input_size: tuple[int, int], threshold: float) -> list[Candidate]:
    (blob,) = outputs if len(outputs) == 1 else (None,)
    if blob is None or blob.ndim != 4 or blob.shape[-1] != 7:
        raise OutputMismatch(f"expected one [1, 1, N, 7] output, got {_shapes(outputs)}")
    width, height = frame_size
    rows = blob.reshape(-1, 7)
    rows = rows[rows[:, 2] > threshold]
    found = []
    for _, class_id, confidence, x0, y0, x1, y1 in rows:
        x0, x1 = (float(np.clip(v, 0, 1)) * width for v in (x0, x1))
        y0, y1 = (float(np.clip(v, 0, 1)) * height for v in (y0, y1))
        if x1 > x0 and y1 > y0:
            found.append(Candidate(int(class_id), float(confidence), (x0, y0, x1 - x0, y1 - y0)))
    return found


def _from_centres(rows: np.ndarray, scores: np.ndarray, sx: float, sy: float,
                  threshold: float) -> list[Candidate]:
    """Rows of [cx, cy, w, h] (scaled by sx, sy to frame pixels) and per-class scores."""
    class_ids = scores.argmax(axis=1)
    confidences = scores[np.arange(len(scores)), class_ids]
    keep = confidences > threshold
    found = []
    for (cx, cy, w, h), class_id, confidence in zip(rows[keep], class_ids[keep],
                                                    confidences[keep], strict=True):
        found.append(Candidate(int(class_id), float(confidence),
                               ((cx - w / 2) * sx, (cy - h / 2) * sy, w * sx, h * sy)))
    return found


def decode_yolo(outputs: Sequence[np.ndarray], frame_size: tuple[int, int],
                input_size: tuple[int, int], threshold: float) -> list[Candidate]:
    if not outputs or any(o.ndim != 2 or o.shape[1] < 6 for o in outputs):
        raise OutputMismatch(f"expected YOLO heads of [N, 5 + classes], got {_shapes(outputs)}")
    rows = np.concatenate(outputs)
    return _from_centres(rows[:, :4], rows[:, 5:], frame_size[0], frame_size[1], threshold)


def decode_yolov5(outputs: Sequence[np.ndarray], frame_size: tuple[int, int],
                  input_size: tuple[int, int], threshold: float) -> list[Candidate]:
    blob = outputs[0] if len(outputs) == 1 else None
    if blob is None or blob.ndim != 3 or blob.shape[2] < 6:
        raise OutputMismatch(f"expected one [1, N, 5 + classes] output, got {_shapes(outputs)}")
    rows = blob[0]
    scores = rows[:, 5:] * rows[:, 4:5]
    sx, sy = frame_size[0] / input_size[0], frame_size[1] / input_size[1]
    return _from_centres(rows[:, :4], scores, sx, sy, threshold)


def decode_yolov8(outputs: Sequence[np.ndarray], frame_size: tuple[int, int],
                  input_size: tuple[int, int], threshold: float) -> list[Candidate]:
    blob = outputs[0] if len(outputs) == 1 else None
    if blob is None or blob.ndim != 3 or blob.shape[1] < 5:
        raise OutputMismatch(f"expected one [1, 4 + classes, N] output, got {_shapes(outputs)}")
    rows = blob[0].T
    sx, sy = frame_size[0] / input_size[0], frame_size[1] / input_size[1]
    return _from_centres(rows[:, :4], rows[:, 4:], sx, sy, threshold)


DECODERS: dict[str, Decoder] = {
    "ssd": decode_ssd, "yolo": decode_yolo, "yolov5": decode_yolov5, "yolov8": decode_yolov8,
}


def _shapes(outputs: Sequence[np.ndarray]) -> str:
    return ", ".join(str(list(o.shape)) for o in outputs) or "nothing"
