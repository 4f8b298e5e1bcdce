"""`hole_rims` on synthetic brick walls: a hole's lit broken sides join its dark room, while
bricks that touch a hole, a plain wall and windows are left alone."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from aerovis.frame import Blob, Frame
from aerovis.stages.base import FrameContext, StageSetup
from aerovis.stages.contours import blob_from_contour
from aerovis.stages.rims import HoleRims, HoleRimsParams

SETUP = StageSetup(base_dir=Path("."))
#: A jagged hole (front opening) and its dark room, smaller and shifted up, so the lit
#: bottom and left sides of the tunnel show between them.
FRONT = np.array([[150, 95], [230, 80], [300, 120], [315, 190], [260, 255], [170, 262],
                  [130, 200]], np.int32)
ROOM = np.array([[166, 94], [232, 86], [298, 124], [308, 178], [258, 230], [172, 238],
                 [160, 170]], np.int32)


def _brick_wall(rng: np.random.Generator, shape: tuple[int, int] = (360, 480)) -> np.ndarray:
    """Bricks of varied red with a fine grain, in a pale mortar grid (BGR float)."""
    height, width = shape
    img = np.empty((height, width, 3), np.float32)
    img[:] = (150, 170, 185)  # mortar
    brick_h, brick_w, joint = 22, 64, 4
    for row, top in enumerate(range(0, height, brick_h)):
        shift = (brick_w // 2) * (row % 2)
        for left in range(-shift, width, brick_w):
            colour = np.float32((60, 80, 150)) * rng.uniform(0.85, 1.15)
            img[top + joint: top + brick_h, max(left + joint, 0): max(left + brick_w, 0)] = colour
    grain = cv2.GaussianBlur(rng.normal(0.0, 1.0, shape).astype(np.float32), (0, 0), 1.0)
    return img * (1.0 + 0.12 * grain)[..., None]


def _with_hole(img: np.ndarray, rng: np.random.Generator, grit: int = 0) -> np.ndarray:
    """The hole drawn like the facade renderer: lit smooth sides, a dark room inside;
    `grit` specks of 4 x 4 px, a fifth darker or lighter, scattered over the sides."""
    front = np.zeros(img.shape[:2], np.uint8)
    cv2.fillPoly(front, [FRONT], 1)
    room = np.zeros_like(front)
    cv2.fillPoly(room, [ROOM], 1)
    rows = np.arange(img.shape[0], dtype=np.float32)[:, None]
    lit = np.clip(0.8 + 0.3 * (rows - 170) / 90, 0.5, 1.1) * np.ones(img.shape[:2], np.float32)
    lit += 0.05 * cv2.GaussianBlur(rng.normal(0, 1, lit.shape).astype(np.float32), (0, 0), 6)
    for _ in range(grit):
        y, x = int(rng.integers(80, 262)), int(rng.integers(130, 315))
        lit[y:y + 4, x:x + 4] *= rng.choice([0.8, 1.2])
    sides = np.float32((58, 72, 120)) * lit[..., None]
    out = img.copy()
    out[front > 0] = sides[front > 0]
    out[(room > 0) & (front > 0)] = (20, 22, 25)
    return out


def _camera(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Sensor noise and 8 bits, then the median blur entry-points runs first."""
    noisy = np.clip(img + rng.normal(0, 1.0, img.shape), 0, 255).astype(np.uint8)
    return cv2.medianBlur(noisy, 5)


def _blob(points: np.ndarray) -> Blob:
    return blob_from_contour(points.reshape(-1, 1, 2).astype(np.int32))


def _run(image: np.ndarray, blobs: list[Blob], **params: float) -> list[Blob]:
    ctx = FrameContext(frame=Frame("test", 0, None, image), image=image)
    ctx.contours = blobs
    HoleRims(HoleRimsParams(**params), SETUP).process(ctx)
    return ctx.contours


def _area(points: np.ndarray) -> float:
    return float(cv2.contourArea(points.reshape(-1, 1, 2).astype(np.int32)))


PIPELINE_PARAMS = {"reach_fraction": 0.25, "edge_fraction": 0.055,
                   "min_shared_fraction": 0.3, "open_px": 5}


def test_a_holes_lit_sides_join_its_dark_room() -> None:
    rng = np.random.default_rng(8)
    image = _camera(_with_hole(_brick_wall(rng), rng), rng)
    truth = _area(FRONT)
    assert _area(ROOM) < 0.85 * truth  # the dark room alone is measured a sixth small
    (grown,) = _run(image, [_blob(ROOM)], **PIPELINE_PARAMS)
    assert grown.area_px == pytest.approx(truth, rel=0.08)
    x, y, _, h = grown.bbox
    fx, fy, _, fh = cv2.boundingRect(FRONT)
    assert abs(y + h - (fy + fh)) <= 6 and abs(x - fx) <= 6  # down and left, to the front


@pytest.mark.parametrize("seed", [9, 10])
def test_gritty_sides_join_too(seed: int) -> None:
    """Specks on the sides make holes in their smooth patch; those are not its border with
    the wall, so the share of border it has with the room stays (haze or a dark exposure
    shrinks the edge threshold until sensor noise does the same)."""
    rng = np.random.default_rng(seed)
    image = _camera(_with_hole(_brick_wall(rng), rng, grit=200), rng)
    (grown,) = _run(image, [_blob(ROOM)], **PIPELINE_PARAMS)
    assert grown.area_px == pytest.approx(_area(FRONT), rel=0.08)


def test_bricks_touching_a_hole_without_sides_are_not_taken() -> None:
    rng = np.random.default_rng(9)
    wall = _brick_wall(rng)
    cv2.fillPoly(wall, [FRONT], (20, 22, 25))  # a hole seen straight through: no sides
    image = _camera(wall, rng)
    (grown,) = _run(image, [_blob(FRONT)], **PIPELINE_PARAMS)
    # No whole brick (4 % of the hole each) is taken, only slivers the outline cut off
    # between it and the joints (a known limit: about 7 % here).
    assert grown.area_px <= 1.08 * _area(FRONT)


def test_a_spur_along_a_joint_is_cut_off_with_the_bricks_beside_it() -> None:
    """A mask that ran 70 px along a mortar joint from a hole seen straight through: the
    bricks above and below that spur share much of their border with it. Opened first, the
    region is the hole again."""
    rng = np.random.default_rng(9)
    wall = _brick_wall(rng)
    cv2.fillPoly(wall, [FRONT], (20, 22, 25))
    image = _camera(wall, rng)
    spur = np.array([[300, 172], [385, 172], [385, 177], [300, 177]], np.int32)
    region = np.zeros(image.shape[:2], np.uint8)
    cv2.fillPoly(region, [FRONT, spur], 1)
    outline = max(cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)[0],
                  key=cv2.contourArea)
    fx, _, fw, _ = cv2.boundingRect(FRONT)
    (kept,) = _run(image, [blob_from_contour(outline)], **PIPELINE_PARAMS)
    assert kept.bbox[2] > fw + 60  # the spur stays, and what it took along
    (cut,) = _run(image, [blob_from_contour(outline)], **PIPELINE_PARAMS, spur_fraction=0.05)
    assert abs(cut.bbox[2] - fw) <= 4 and abs(cut.bbox[0] - fx) <= 2, cut.bbox
    assert cut.area_px == pytest.approx(_area(FRONT), rel=0.08)


def test_a_plain_wall_and_windows_are_left_alone() -> None:
    rng = np.random.default_rng(10)
    plain = np.full((360, 480, 3), (150, 160, 170), np.float32)
    cv2.fillPoly(plain, [ROOM], (20, 22, 25))
    window = np.array([[360, 60], [440, 60], [440, 160], [360, 160]], np.int32)
    cv2.fillPoly(plain, [window], (30, 30, 30))
    image = _camera(plain, rng)
    hole, pane = _run(image, [_blob(ROOM), _blob(window)], **PIPELINE_PARAMS)
    assert hole.area_px <= 1.05 * _area(ROOM)
    assert np.array_equal(pane.points, _blob(window).points)


def test_params_are_checked() -> None:
    with pytest.raises(ValidationError, match="edge_fraction"):
        HoleRimsParams(edge_fraction=0)
