"""Wall-plane geometry: yaw from windows' horizontal sides, and areas measured on the plane,
checked on the exact projected outlines of the rendered facades."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from aerovis.calibration import Calibration
from aerovis.wall import densify, estimate_yaw_tan, polygon_area, to_wall, wall_lines

from conftest import SAMPLES, read_jsonl

CAMERA = Calibration(image_size=(1280, 720), fx_px=900.0, fy_px=900.0)
FACADES = read_jsonl(SAMPLES / "facades" / "truth.jsonl")


def _outline(obj: dict) -> np.ndarray:
    return np.array(obj["polygon"], np.float32)


@pytest.mark.parametrize("row", [r for r in FACADES if r["objects"]], ids=lambda r: r["file"])
def test_yaw_and_area_from_exact_outlines(row: dict) -> None:
    windows = [_outline(o) for o in row["objects"] if o["label"] == "window"]
    estimate = estimate_yaw_tan([(w, w) for w in windows], CAMERA)
    yaw_tan = math.tan(math.radians(row["yaw_deg"]))
    if estimate is not None:
        assert math.degrees(math.atan(estimate)) == pytest.approx(row["yaw_deg"], abs=0.5)
    for obj in row["objects"]:
        on_wall = to_wall(_outline(obj), CAMERA, row["distance_m"], yaw_tan)
        assert polygon_area(on_wall) == pytest.approx(obj["area_m2"], rel=0.005), obj


def test_facing_wall_is_the_pinhole_formula() -> None:
    square = np.array([[600, 300], [700, 300], [700, 400], [600, 400]], np.float32)
    area = polygon_area(to_wall(square, CAMERA, 2.0, 0.0))
    assert area == pytest.approx(100 * 100 * (2.0 / 900.0) ** 2)


def test_densify_steps_every_pixel() -> None:
    dense = densify(np.array([[0, 0], [10, 0], [10, 5]], np.int32))
    assert len(dense) == 10 + 5 + 10
    assert np.allclose(dense[:3], [[0, 0], [1, 0], [2, 0]])


def test_too_few_sides_give_no_estimate() -> None:
    assert estimate_yaw_tan([], CAMERA) is None
    tall = np.array([[100, 100], [104, 100], [104, 400], [100, 400]], np.float32)
    assert estimate_yaw_tan([(tall, tall)], CAMERA) is None


def _turned_windows() -> tuple[dict, list[np.ndarray]]:
    row = next(r for r in FACADES if r["file"] == "facades/plain-yaw10-5m.jpg")
    windows = [_outline(o) for o in row["objects"] if o["label"] == "window"]
    assert len(windows) >= 2
    return row, windows


def test_one_skewed_outline_does_not_skew_the_wall() -> None:
    """A window whose top side came out tilted (a frame found on part of it) is left out of
    the estimate instead of dragging it off."""
    row, windows = _turned_windows()
    bad = windows[0].copy()
    bad[1, 1] += 0.12 * (bad[1, 0] - bad[0, 0])  # the top right corner 12 % of the width low
    estimate = estimate_yaw_tan([(w, w) for w in [bad, *windows[1:]]], CAMERA)
    assert estimate is not None
    assert math.degrees(math.atan(estimate)) == pytest.approx(row["yaw_deg"], abs=0.5)


def test_a_rolled_camera_still_gives_the_walls_yaw() -> None:
    """Camera roll tilts horizontal and vertical sides alike; the vertical sides measure it,
    so the yaw is still the wall's."""
    row, windows = _turned_windows()
    roll = math.radians(1.5)
    centre = np.array(CAMERA.principal_point(), np.float32)
    turn = np.array([[math.cos(roll), -math.sin(roll)], [math.sin(roll), math.cos(roll)]],
                    np.float32)
    rolled = [((w - centre) @ turn.T + centre).astype(np.float32) for w in windows]
    estimate = estimate_yaw_tan([(w, w) for w in rolled], CAMERA)
    assert estimate is not None
    assert math.degrees(math.atan(estimate)) == pytest.approx(row["yaw_deg"], abs=0.7)


@pytest.mark.parametrize("name", ["brick-yaw10-3m.jpg", "brick-yaw5-5m.jpg", "brick-4m.jpg",
                                  "brick-bare-dark-3m.jpg"])
def test_brick_courses_give_the_walls_yaw(name: str) -> None:
    """The long horizontal joints of a brick wall, in the rendered pictures (dark included),
    give its yaw without any window."""
    row = next(r for r in FACADES if r["file"] == f"facades/{name}")
    gray = cv2.imread(str(SAMPLES / row["file"]), cv2.IMREAD_GRAYSCALE)
    lines = wall_lines(gray, 0.15 * gray.shape[1])
    assert len(lines) >= 8
    estimate = estimate_yaw_tan([], CAMERA, lines)
    assert estimate is not None
    assert math.degrees(math.atan(estimate)) == pytest.approx(row["yaw_deg"], abs=0.5)


def test_a_plain_wall_has_no_lines_to_go_by() -> None:
    gray = cv2.imread(str(SAMPLES / "facades" / "plain-bare-3m.jpg"), cv2.IMREAD_GRAYSCALE)
    assert wall_lines(gray, 0.15 * gray.shape[1]) == []


def test_an_outline_whose_uprights_lean_apart_is_left_out() -> None:
    """One sheared window outline (its bottom right corner pulled sideways) would give a
    wall tens of degrees off; it is no rectangle on the wall and gives no estimate."""
    sheared = np.array([[800, 295], [980, 295], [1000, 533], [804, 518]], np.float32)
    assert estimate_yaw_tan([(sheared, sheared)], CAMERA) is None
