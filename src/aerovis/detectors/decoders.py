"""Turn a network's raw outputs into (class id, confidence, box) candidates in frame pixels.

- `ssd`: one [1, 1, N, 7] blob of [image, class, confidence, x0, y0, x1, y1], normalised
  (Caffe and TensorFlow SSDs through OpenCV's DetectionOutput layer).
- `yolo`: Darknet YOLO heads, rows of [cx, cy, w, h, objectness, class scores...] relative to
  the input; OpenCV already multiplies the class scores by the objectness.
- `yolov5`: an ONNX export with [1, N, 5 + C] rows in input pixels, objectness separate.
- `yolov8`: an ONNX export with [1, 4 + C, N] columns in input pixels, no objectness.
- `yolox`: YOLOX's raw (not decoded) head, [1, N, 5 + C] rows of [dx, dy, log w, log h,
  objectness, class scores] over the stride 8, 16 and 32 grids of the input (N is the
  number of grid cells, which tells it apart from a yolov5 export); score = objectness x
  class score.

Every decoder returns boxes in the pixels of `frame_size`, the size the whole network input
stands for: the frame for a stretched input, the frame plus its padding for a letterbox.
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
        # Not clipped here: suppression compares the boxes the network meant, and the stage
        # clips to the frame afterwards (clipping first made a box cut by the frame edge
        # overlap, and suppress, the in-frame boxes beside it).
        x0, x1 = float(x0) * width, float(x1) * width
        y0, y1 = float(y0) * height, float(y1) * height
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


YOLOX_STRIDES = (8, 16, 32)


def yolox_grid(input_size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Per output row: the (column, row) of its grid cell and its stride, in YOLOX's order
    (all stride-8 cells row by row, then stride 16, then 32)."""
    width, height = input_size
    cells, strides = [], []
    for stride in YOLOX_STRIDES:
        xs, ys = np.meshgrid(np.arange(width // stride), np.arange(height // stride))
        cells.append(np.stack([xs.ravel(), ys.ravel()], axis=1))
        strides.append(np.full(xs.size, stride))
    return np.concatenate(cells).astype(np.float32), np.concatenate(strides).astype(np.float32)


def decode_yolox(outputs: Sequence[np.ndarray], frame_size: tuple[int, int],
                 input_size: tuple[int, int], threshold: float) -> list[Candidate]:
    blob = outputs[0] if len(outputs) == 1 else None
    cells, strides = yolox_grid(input_size)
    if blob is None or blob.ndim != 3 or blob.shape[2] < 6 or blob.shape[1] != len(cells):
        raise OutputMismatch(f"expected one [1, {len(cells)}, 5 + classes] output (the raw "
                             f"stride 8/16/32 grids of a {input_size[0]}x{input_size[1]} "
                             f"input), got {_shapes(outputs)}")
    rows = blob[0]
    centres = (rows[:, :2] + cells) * strides[:, None]
    sizes = np.exp(np.minimum(rows[:, 2:4], 20.0)) * strides[:, None]
    scores = rows[:, 5:] * rows[:, 4:5]
    sx, sy = frame_size[0] / input_size[0], frame_size[1] / input_size[1]
    return _from_centres(np.concatenate([centres, sizes], axis=1), scores, sx, sy, threshold)


DECODERS: dict[str, Decoder] = {
    "ssd": decode_ssd, "yolo": decode_yolo, "yolov5": decode_yolov5, "yolov8": decode_yolov8,
    "yolox": decode_yolox,
}


def _shapes(outputs: Sequence[np.ndarray]) -> str:
    return ", ".join(str(list(o.shape)) for o in outputs) or "nothing"
