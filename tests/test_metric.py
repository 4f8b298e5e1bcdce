"""Metric area: the pinhole model against the report's linear formula, distances per frame,
calibrations at other resolutions, and the inputs that must be refused."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from aerovis.calibration import Calibration, load_calibration
from aerovis.distance import load_distance_log
from aerovis.errors import CalibrationError, UsageError
from aerovis.frame import Frame

from conftest import REPO

CALIBRATION = REPO / "calibrations" / "sample-1280x720.yaml"
F_PX = 900.0


def _square_picture(side_m: float, distance_m: float, size=(1280, 720)) -> np.ndarray:
    """A dark square of `side_m` on a pale wall at `distance_m`, camera with f = 900 px."""
    width, height = size
    scale = width / 1280
    side_px = side_m * F_PX * scale / distance_m
    image = np.full((height, width, 3), 185, np.uint8)
    x0, y0 = width / 2 - side_px / 2, height / 2 - side_px / 2
    cv2.rectangle(image, (round(x0), round(y0)), (round(x0 + side_px) - 1,
                                                  round(y0 + side_px) - 1), (40, 40, 40), -1)
    return image


def _calibration_file(tmp_path: Path, size=(1280, 720)) -> Path:
    path = tmp_path / "cal.yaml"
    Calibration(image_size=size, fx_px=F_PX, fy_px=F_PX).save(path)
    return path


def _detect_one(cli, image: np.ndarray, tmp_path: Path, *args: str) -> dict:
    picture = tmp_path / "wall.png"
    cv2.imwrite(str(picture), image)
    result = cli("detect", picture, "-p", "entry-points", "-q", *args)
    assert result.code == 0, result.stderr
    (detection,) = result.records[0]["detections"]
    return detection


def test_pinhole_area_is_right_at_2_m_where_the_linear_formula_is_not(cli, tmp_path) -> None:
    """A 0.5 m square at 2 m with a calibration made at 1 m: the report's PPM' = PPM * DC / D'C
    gives half the true area; the pinhole model gives the true area."""
    calibration = _calibration_file(tmp_path)
    detection = _detect_one(cli, _square_picture(0.5, 2.0), tmp_path, "-c", calibration,
                            "--distance", "2")
    assert detection["area_m2"] == pytest.approx(0.25, rel=0.02)
    assert detection["width_m"] == pytest.approx(0.5, rel=0.02)
    assert detection["height_m"] == pytest.approx(0.5, rel=0.02)
    ppm_at_1m = detection["area_px"] * (2.0 / 1.0) ** 2 / 0.25  # px per m2 at DC = 1 m
    linear = detection["area_px"] / (ppm_at_1m * 1.0 / 2.0)
    assert linear == pytest.approx(0.125, rel=0.02)  # half the truth


def test_a_calibration_scales_to_a_smaller_frame_of_the_same_aspect(cli, tmp_path) -> None:
    calibration = _calibration_file(tmp_path)
    detection = _detect_one(cli, _square_picture(0.5, 2.0, size=(640, 360)), tmp_path,
                            "-c", calibration, "--distance", "2")
    assert detection["area_m2"] == pytest.approx(0.25, rel=0.03)


def test_passable_compares_the_drone_with_the_opening(cli, tmp_path) -> None:
    calibration = _calibration_file(tmp_path)
    wide = _detect_one(cli, _square_picture(0.5, 2.0), tmp_path, "-c", calibration,
                       "--distance", "2")
    narrow = _detect_one(cli, _square_picture(0.3, 2.0), tmp_path, "-c", calibration,
                         "--distance", "2")
    assert wide["passable"] is True  # 0.40 x 0.25 m with margins fits 0.5 x 0.5
    assert narrow["passable"] is False  # 0.40 m does not fit 0.30 m


def test_a_region_a_brick_tall_is_no_entry_where_the_distance_is_known(cli, tmp_path) -> None:
    """A 0.5 m opening and a 0.22 x 0.07 m dark patch (a brick's size) at 2 m: in pixels the
    patch is as large as a window 6 m away; in metres it is under `min_side_m` (0.2 m in
    entry-points) and is dropped. Without a distance nothing can be measured and both stay."""
    image = _square_picture(0.5, 2.0)
    brick_w, brick_h = (round(s * F_PX / 2.0) for s in (0.22, 0.07))
    cv2.rectangle(image, (100, 100), (100 + brick_w - 1, 100 + brick_h - 1), (40, 40, 40), -1)
    picture = tmp_path / "wall.png"
    cv2.imwrite(str(picture), image)
    calibration = _calibration_file(tmp_path)
    measured = cli("detect", picture, "-p", "entry-points", "-q", "-c", calibration,
                   "--distance", "2")
    assert measured.code == 0, measured.stderr
    (opening,) = measured.records[0]["detections"]
    assert opening["width_m"] == pytest.approx(0.5, rel=0.02)
    unmeasured = cli("detect", picture, "-p", "entry-points", "-q")
    assert unmeasured.code == 0, unmeasured.stderr
    assert len(unmeasured.records[0]["detections"]) == 2


def test_distance_log_interpolates_and_gives_null_far_from_entries(tmp_path) -> None:
    log = tmp_path / "sonar.csv"
    # a byte-order mark and a surplus field on one row, as spreadsheet exports have
    log.write_text("\ufefft,distance_m\n0.0,4.0\n1.0,2.0,extra\n5.0,3.0\n")
    distances = load_distance_log(log, tolerance=1.0)
    at = lambda t: distances(Frame("x", 0, t, np.zeros((1, 1, 3), np.uint8)))  # noqa: E731
    assert at(0.5) == pytest.approx(3.0)
    assert at(1.0) == 2.0
    assert at(1.8) == pytest.approx(2.0)  # only one entry near: the nearest
    assert at(3.0) is None  # 2 s from any entry
    assert at(None) is None
    jsonl = tmp_path / "sonar.jsonl"
    jsonl.write_text('{"frame": 0, "distance_m": 2.5}\n{"frame": 10, "distance_m": 3.5}\n')
    by_frame = load_distance_log(jsonl)
    assert by_frame(Frame("x", 5, None, np.zeros((1, 1, 3), np.uint8))) == pytest.approx(3.0)


def test_frames_without_a_distance_get_null_metric_fields_and_one_warning(cli, tmp_path):
    calibration = _calibration_file(tmp_path)
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(3):
        cv2.imwrite(str(folder / f"{i}.png"), _square_picture(0.5, 2.0))
    log = tmp_path / "log.jsonl"
    log.write_text('{"frame": 0, "distance_m": 2.0}\n')
    result = cli("detect", folder, "-p", "entry-points", "-c", calibration,
                 "--distance-log", log, "--distance-tolerance", "0")
    assert result.code == 0
    first, *rest = result.records
    assert first["detections"][0]["area_m2"] == pytest.approx(0.25, rel=0.02)
    for record in rest:
        detection = record["detections"][0]
        assert detection["area_m2"] is None and detection["passable"] is None
    assert "warning: 2 frame(s): no distance for the frame" in result.stderr


def test_calibration_round_trips(tmp_path) -> None:
    path = tmp_path / "c.yaml"
    original = Calibration(image_size=(640, 480), fx_px=500.0, fy_px=510.0, cx_px=320.0,
                           cy_px=240.0, dist_coeffs=(0.1, -0.01, 0.0, 0.0, 0.0))
    original.save(path)
    assert load_calibration(path) == original
    assert json.loads(json.dumps(load_calibration(CALIBRATION).source))["area_m2"] == 0.22
    with pytest.raises(CalibrationError):
        original.for_size(640, 360)
    assert original.for_size(1280, 960).fx_px == 1000.0
    assert math.isclose(Calibration.from_reference((1280, 720), 178200, 0.22, 1.0).fx_px, 900.0)
    with pytest.raises(UsageError):
        load_distance_log(tmp_path / "none.csv")
