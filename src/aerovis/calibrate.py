"""Making calibrations: from a picture of a known object at a known distance (seed 001), or
from chessboard pictures (full intrinsics and lens distortion, with cv2.calibrateCamera)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from aerovis.calibration import Calibration
from aerovis.errors import CalibrationError, InputError, UsageError
from aerovis.frame import Detection, Frame
from aerovis.pipeline.loader import PipelineSpec
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.sources.images import read_image as read_image_file

#: Two candidates whose areas are this close are equally likely to be the reference object.
AMBIGUOUS_AREA_RATIO = 0.8


def read_image(path: Path) -> np.ndarray:
    """An image file as BGR, or InputError naming it."""
    if not path.is_file():
        raise InputError(f"no such image: {path}", "check the path")
    image = read_image_file(path)
    if image is None:
        raise InputError(f"{path}: cannot be decoded as an image (not an image, or cut short)",
                         "give a complete PNG or JPEG picture")
    return image


def parse_roi(text: str) -> tuple[int, int, int, int]:
    """`x,y,w,h` in pixels."""
    try:
        x, y, w, h = (int(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--roi must be x,y,w,h in whole pixels, got {text!r}") from None
    if w <= 0 or h <= 0 or x < 0 or y < 0:
        raise UsageError(f"--roi needs x, y >= 0 and w, h > 0, got {text!r}")
    return x, y, w, h


def pick_reference(
    detections: list[Detection], roi: tuple[int, int, int, int] | None, image: Path
) -> Detection:
    """The calibration object: the largest detection (inside `roi`), refusing ambiguity."""
    if roi is not None:
        x, y, w, h = roi
        detections = [d for d in detections
                      if x <= d.center[0] < x + w and y <= d.center[1] < y + h]
    where = " inside --roi" if roi is not None else ""
    if not detections:
        raise CalibrationError(
            f"{image}: the pipeline found no object{where}",
            "check the picture shows the reference object whole, or try another --pipeline",
        )
    ranked = sorted(detections, key=lambda d: d.area_px, reverse=True)
    if len(ranked) > 1 and ranked[1].area_px >= AMBIGUOUS_AREA_RATIO * ranked[0].area_px:
        boxes = "; ".join(f"bbox {list(d.bbox)}" for d in ranked[:2])
        raise CalibrationError(
            f"{image}: {len(ranked)} objects of similar size{where} ({boxes})",
            "choose one with --roi x,y,w,h",
        )
    return ranked[0]


@dataclass(frozen=True)
class ReferenceResult:
    calibration: Calibration
    reference: Detection


def calibrate_from_reference(
    image_path: Path, area_m2: float, distance_m: float, spec: PipelineSpec,
    roi: tuple[int, int, int, int] | None = None, camera: str = "camera",
) -> ReferenceResult:
    """Seed 001's calibration, done with the pinhole model: f = d * sqrt(area_px / area_m2)."""
    for name, value in (("--area", area_m2), ("--dist", distance_m)):
        if not (np.isfinite(value) and value > 0):
            raise UsageError(f"{name} must be a positive number, got {value}")
    image = read_image(image_path)
    detections = PipelineRunner(spec).process(Frame(str(image_path), 0, None, image))
    reference = pick_reference(detections, roi, image_path)
    height, width = image.shape[:2]
    calibration = Calibration.from_reference(
        (width, height), reference.area_px, area_m2, distance_m, camera=camera,
        image=str(image_path), pipeline=spec.name, bbox=list(reference.bbox),
    )
    return ReferenceResult(calibration, reference)


def parse_board(text: str) -> tuple[int, int]:
    """`9x6`: inner corners per row and per column."""
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--chessboard must be COLSxROWS inner corners, e.g. 9x6, got {text!r}") \
            from None
    if cols < 2 or rows < 2:
        raise UsageError(f"--chessboard needs at least 2x2 inner corners, got {text!r}")
    return cols, rows


@dataclass(frozen=True)
class ChessboardResult:
    calibration: Calibration
    rms_px: float
    views: int


def calibrate_from_chessboards(
    images: list[Path], board: tuple[int, int], square_m: float, camera: str = "camera"
) -> ChessboardResult:
    """Camera matrix and distortion from pictures of a flat chessboard (cv2.calibrateCamera)."""
    if not (np.isfinite(square_m) and square_m > 0):
        raise UsageError(f"--square-m must be a positive number, got {square_m}")
    cols, rows = board
    grid = np.zeros((cols * rows, 3), np.float32)
    grid[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    object_points, image_points = [], []
    size: tuple[int, int] | None = None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    for path in images:
        gray = cv2.cvtColor(read_image(path), cv2.COLOR_BGR2GRAY)
        this_size = (gray.shape[1], gray.shape[0])
        if size is not None and this_size != size:
            raise CalibrationError(
                f"{path} is {this_size[0]}x{this_size[1]}, the others {size[0]}x{size[1]}",
                "calibrate each resolution separately",
            )
        size = this_size
        found, corners = cv2.findChessboardCorners(gray, (cols, rows))
        if not found:
            raise CalibrationError(
                f"{path}: no {cols}x{rows} chessboard found",
                "check --chessboard counts inner corners, and that the board is whole and sharp",
            )
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)
        object_points.append(grid)
        image_points.append(corners)
    assert size is not None
    rms, matrix, dist, _, _ = cv2.calibrateCamera(object_points, image_points, size, None, None)
    calibration = Calibration(
        image_size=size, fx_px=float(matrix[0, 0]), fy_px=float(matrix[1, 1]),
        cx_px=float(matrix[0, 2]), cy_px=float(matrix[1, 2]),
        dist_coeffs=tuple(float(c) for c in dist.ravel()), camera=camera,
        source={"method": "chessboard", "board": f"{cols}x{rows}", "square_m": square_m,
                "views": len(images), "reprojection_rms_px": round(float(rms), 4)},
    )
    return ChessboardResult(calibration, float(rms), len(images))
