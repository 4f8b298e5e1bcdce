"""Making calibrations: from a picture of a known object at a known distance (seed 001), or
from chessboard pictures (full intrinsics and lens distortion, with cv2.calibrateCamera)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from aerovis.calibration import Calibration, plausible_focal
from aerovis.errors import CalibrationError, InputError, UsageError
from aerovis.frame import Detection, Frame
from aerovis.pipeline.loader import PipelineSpec
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.sources.images import read_image as read_image_file

#: Two candidates whose areas are this close are equally likely to be the reference object.
AMBIGUOUS_AREA_RATIO = 0.8


def read_image(path: Path) -> np.ndarray:
    """An image file as BGR, or InputError naming it."""
    if path.is_dir():
        raise InputError(f"{path} is a folder, not a picture",
                         "give the pictures themselves, e.g. calib/*.png")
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


def touches_edge(bbox: tuple[int, int, int, int], size: tuple[int, int]) -> bool:
    """Whether a box reaches the picture's border (its object may go on beyond it)."""
    x, y, w, h = bbox
    return x <= 0 or y <= 0 or x + w >= size[0] or y + h >= size[1]


def pick_reference(
    detections: list[Detection], roi: tuple[int, int, int, int] | None, image: Path,
    size: tuple[int, int],
) -> Detection:
    """The calibration object: the largest detection (inside `roi`) seen whole (not cut by
    the picture's border: its area would be too small, or it is the floor or the sky),
    refusing ambiguity."""
    if roi is not None:
        x, y, w, h = roi
        detections = [d for d in detections
                      if x <= d.center[0] < x + w and y <= d.center[1] < y + h]
    where = " inside --roi" if roi is not None else ""
    whole = [d for d in detections if not touches_edge(d.bbox, size)]
    if detections and not whole:
        largest = max(detections, key=lambda d: d.area_px)
        raise CalibrationError(
            f"{image}: the object found{where} (bbox {list(largest.bbox)}) touches the "
            "picture's edge, so its area is not all in the picture",
            "photograph the reference object whole, with a margin around it",
        )
    detections = whole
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
    height, width = image.shape[:2]
    reference = pick_reference(detections, roi, image_path, (width, height))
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


#: cv2.calibrateCamera needs at least this many views to solve for the focal length at all;
#: fewer give a number that fits the corners exactly (RMS 0) and means nothing.
MIN_CHESSBOARD_VIEWS = 3
#: OpenCV's guidance for a calibration that holds up: 10 or more views.
RECOMMENDED_CHESSBOARD_VIEWS = 10
#: Boards whose normals differ by less than this leave the focal length undetermined (views
#: of a board turned only about the optical axis, or moved without tilting, are alike).
MIN_TILT_SPREAD_DEG = 10.0
#: A focal length known worse than this share (one standard deviation) is reported.
MAX_FOCAL_UNCERTAINTY = 0.02


#: A picture narrower than this holds no board (and OpenCV's search fails an assertion on
#: one under about 15 px).
MIN_BOARD_PICTURE_PX = 32
#: A square's side beyond this is no printed board (float32 corner grids overflow far above).
MAX_SQUARE_M = 10.0
#: More inner corners than this is no printed board (and would allocate gigabytes).
MAX_BOARD_CORNERS = 10_000


@dataclass(frozen=True)
class ChessboardResult:
    calibration: Calibration
    rms_px: float
    views: int
    #: Reprojection error of each picture, px, in the order given.
    per_view_px: list[tuple[str, float]]
    #: One standard deviation of fx and fy as estimated by OpenCV, px.
    focal_sd_px: tuple[float, float]
    #: Largest angle between two views' board normals, degrees.
    tilt_spread_deg: float
    #: Why the result may not be trusted (few views, views alike, focal length uncertain).
    warnings: list[str]


def tilt_spread_deg(rotations: list[np.ndarray]) -> float:
    """The largest angle between the board normals of any two views, degrees."""
    normals = [cv2.Rodrigues(r)[0][:, 2] for r in rotations]
    spread = 0.0
    for i, first in enumerate(normals):
        for second in normals[i + 1:]:
            cosine = float(np.clip(np.dot(first, second), -1.0, 1.0))
            spread = max(spread, float(np.degrees(np.arccos(cosine))))
    return spread


def calibrate_from_chessboards(
    images: list[Path], board: tuple[int, int], square_m: float, camera: str = "camera"
) -> ChessboardResult:
    """Camera matrix and distortion from pictures of a flat chessboard (cv2.calibrateCamera).

    Refuses fewer than MIN_CHESSBOARD_VIEWS pictures; warns when there are fewer than OpenCV
    recommends, when the board was not tilted differently between views, or when OpenCV's own
    uncertainty of the focal length is large."""
    folder = next((path for path in images if path.is_dir()), None)
    if folder is not None:  # before counting: `calib/` is one argument but many pictures
        raise InputError(f"{folder} is a folder, not a picture",
                         f"give the pictures themselves, e.g. {folder}/*.png")
    if len(images) < MIN_CHESSBOARD_VIEWS:
        raise UsageError(
            f"a chessboard calibration needs at least {MIN_CHESSBOARD_VIEWS} pictures, got "
            f"{len(images)} (one view fits any focal length)",
            f"take {RECOMMENDED_CHESSBOARD_VIEWS} or more pictures of the board, tilted "
            "differently in each",
        )
    if not (np.isfinite(square_m) and 0 < square_m <= MAX_SQUARE_M):
        raise UsageError(f"--square-m must be a positive number up to {MAX_SQUARE_M:g} m, got "
                         f"{square_m}", "the side of one square in metres, e.g. 0.025")
    cols, rows = board
    if cols * rows > MAX_BOARD_CORNERS:
        raise UsageError(f"--chessboard {cols}x{rows}: more than {MAX_BOARD_CORNERS} inner "
                         "corners", "count the inner corners of the printed board, e.g. 9x6")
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
        if min(this_size) < MIN_BOARD_PICTURE_PX:
            raise CalibrationError(
                f"{path} is {this_size[0]}x{this_size[1]} px, too small to hold a chessboard",
                "give the camera's own pictures of the board, at its full resolution")
        try:
            found, corners = cv2.findChessboardCorners(gray, (cols, rows))
        except cv2.error:  # OpenCV's own checks on a picture it cannot search
            found, corners = False, None
        if not found:
            raise CalibrationError(
                f"{path}: no {cols}x{rows} chessboard found",
                "check --chessboard counts inner corners, and that the board is whole and sharp",
            )
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)
        object_points.append(grid)
        image_points.append(corners)
    assert size is not None
    rms, matrix, dist, rotations, _, sd_intrinsics, _, per_view = cv2.calibrateCameraExtended(
        object_points, image_points, size, None, None)
    fx, fy = float(matrix[0, 0]), float(matrix[1, 1])
    if not (plausible_focal(fx) and plausible_focal(fy)):
        raise CalibrationError(
            f"the chessboards give focal lengths of {fx:.4g} and {fy:.4g} px, not a camera",
            "take 10 or more pictures of the board, tilted differently in each",
        )
    focal_sd = (float(sd_intrinsics.ravel()[0]), float(sd_intrinsics.ravel()[1]))
    spread = tilt_spread_deg(list(rotations))
    calibration = Calibration(
        image_size=size, fx_px=fx, fy_px=fy,
        cx_px=float(matrix[0, 2]), cy_px=float(matrix[1, 2]),
        dist_coeffs=tuple(float(c) for c in dist.ravel()), camera=camera,
        source={"method": "chessboard", "board": f"{cols}x{rows}", "square_m": square_m,
                "views": len(images), "reprojection_rms_px": round(float(rms), 4),
                "fx_sd_px": round(focal_sd[0], 2), "fy_sd_px": round(focal_sd[1], 2),
                "tilt_spread_deg": round(spread, 1)},
    )
    return ChessboardResult(
        calibration, float(rms), len(images),
        [(str(p), float(e)) for p, e in zip(images, per_view.ravel(), strict=True)],
        focal_sd, spread, _chessboard_warnings(len(images), spread, (fx, fy), focal_sd),
    )


def _chessboard_warnings(
    views: int, spread_deg: float, focal: tuple[float, float], focal_sd: tuple[float, float]
) -> list[str]:
    warnings = []
    if views < RECOMMENDED_CHESSBOARD_VIEWS:
        warnings.append(f"{views} views; OpenCV recommends {RECOMMENDED_CHESSBOARD_VIEWS} or "
                        "more for a calibration that holds up")
    if spread_deg < MIN_TILT_SPREAD_DEG:
        warnings.append(
            f"the board faces the same way in every view (normals within {spread_deg:.1f} "
            "degrees), which leaves the focal length undetermined; tilt it by 20 to 45 degrees "
            "in different directions between pictures")
    uncertain = [(name, sd / f) for name, f, sd in zip(("fx", "fy"), focal, focal_sd,
                                                       strict=True)
                 if not (np.isfinite(sd) and sd <= MAX_FOCAL_UNCERTAINTY * f)]
    if uncertain:
        shown = ", ".join(f"{name} +/- {share:.1%}" for name, share in uncertain)
        warnings.append(f"the focal length is uncertain ({shown}); add views at other angles "
                        "and distances")
    return warnings
