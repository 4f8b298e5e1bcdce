"""Each seed-000 stage against the OpenCV calls it stands for, on small synthetic frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from aerovis.frame import Frame
from aerovis.pipeline.loader import load_pipeline_text
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.stages.base import FrameContext, StageSetup
from aerovis.stages.circle import EnclosingCircle, EnclosingCircleParams
from aerovis.stages.color import HsvMask, HsvMaskParams
from aerovis.stages.contours import Contours, ContoursParams
from aerovis.stages.morphology import Morphology, MorphologyParams

SETUP = StageSetup(base_dir=Path("."))


def _ctx(image: np.ndarray) -> FrameContext:
    return FrameContext(frame=Frame("test", 0, None, image), image=image)


def _random_hsv_image(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    hsv = np.stack(
        [rng.integers(0, 180, (64, 96)), rng.integers(0, 256, (64, 96)),
         rng.integers(0, 256, (64, 96))], axis=-1,
    ).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)


def test_hsv_mask_ors_ranges_like_the_seeds_add() -> None:
    image = _random_hsv_image(1)
    ranges = [[[0, 100, 20], [5, 255, 255]], [[175, 100, 20], [179, 255, 255]]]
    ctx = _ctx(image)
    HsvMask(HsvMaskParams(ranges=ranges), SETUP).process(ctx)
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    expected = cv2.add(cv2.inRange(hsv, np.array(ranges[0][0], np.uint8),
                                   np.array(ranges[0][1], np.uint8)),
                       cv2.inRange(hsv, np.array(ranges[1][0], np.uint8),
                                   np.array(ranges[1][1], np.uint8)))
    assert ctx.mask is not None and np.array_equal(ctx.mask, expected)
    assert 0 < np.count_nonzero(expected) < expected.size


def test_a_wrapping_hue_range_equals_the_two_halves() -> None:
    image = _random_hsv_image(2)
    one, two = _ctx(image), _ctx(image)
    HsvMask(HsvMaskParams(ranges=[[[175, 100, 20], [5, 255, 255]]]), SETUP).process(one)
    HsvMask(HsvMaskParams(ranges=[[[175, 100, 20], [179, 255, 255]],
                                  [[0, 100, 20], [5, 255, 255]]]), SETUP).process(two)
    assert np.array_equal(one.mask, two.mask)


def test_erode_and_dilate_match_opencvs_none_kernel() -> None:
    rng = np.random.default_rng(3)
    mask = (rng.random((80, 120)) > 0.4).astype(np.uint8) * 255
    for op, call in (("erode", cv2.erode), ("dilate", cv2.dilate)):
        ctx = _ctx(np.zeros((80, 120, 3), np.uint8))
        ctx.mask = mask.copy()
        Morphology(MorphologyParams(op=op, iterations=2), SETUP).process(ctx)
        assert np.array_equal(ctx.mask, call(mask, None, iterations=2)), op


def test_open_close_and_zero_iterations() -> None:
    mask = np.zeros((40, 40), np.uint8)
    mask[10:30, 10:30] = 255
    mask[5, 5] = 255  # a speck that opening removes
    ctx = _ctx(np.zeros((40, 40, 3), np.uint8))
    ctx.mask = mask.copy()
    Morphology(MorphologyParams(op="open", kernel_px=3), SETUP).process(ctx)
    assert ctx.mask[5, 5] == 0 and ctx.mask[20, 20] == 255
    ctx.mask = mask.copy()
    Morphology(MorphologyParams(op="dilate", iterations=0), SETUP).process(ctx)
    assert np.array_equal(ctx.mask, mask)


def _squares_mask() -> np.ndarray:
    mask = np.zeros((100, 200), np.uint8)
    mask[10:20, 10:20] = 255    # 9x9 contour area 81
    mask[40:70, 40:70] = 255    # 29x29 -> 841
    mask[10:30, 120:140] = 255  # 19x19 -> 361
    return mask


def test_contours_measure_filter_and_rank() -> None:
    ctx = _ctx(np.zeros((100, 200, 3), np.uint8))
    ctx.mask = _squares_mask()
    Contours(ContoursParams(keep="largest"), SETUP).process(ctx)
    (largest,) = ctx.contours
    assert largest.area_px == 841.0
    assert largest.bbox == (40, 40, 30, 30)
    assert largest.center == (54.5, 54.5)
    Contours(ContoursParams(keep="top_k", k=2), SETUP).process(ctx)
    assert [b.area_px for b in ctx.contours] == [841.0, 361.0]
    Contours(ContoursParams(min_area_px=100, max_area_px=500), SETUP).process(ctx)
    assert [b.area_px for b in ctx.contours] == [361.0]
    ctx.mask = np.zeros((100, 200), np.uint8)
    Contours(ContoursParams(keep="largest"), SETUP).process(ctx)
    assert ctx.contours == []


def test_enclosing_circle_adds_radius_and_drops_small_ones() -> None:
    ctx = _ctx(np.zeros((100, 200, 3), np.uint8))
    ctx.mask = _squares_mask()
    Contours(ContoursParams(), SETUP).process(ctx)
    EnclosingCircle(EnclosingCircleParams(min_radius_px=10), SETUP).process(ctx)
    radii = sorted(round(b.extra["radius_px"], 1) for b in ctx.contours)
    assert radii == [13.4, 20.5]  # the 9x9 square (radius 6.4) is dropped


def test_a_flat_contour_gets_its_box_centre() -> None:
    ctx = _ctx(np.zeros((50, 50, 3), np.uint8))
    ctx.mask = np.zeros((50, 50), np.uint8)
    ctx.mask[20, 5:45] = 255  # one-pixel line: zero area, zero m00
    Contours(ContoursParams(), SETUP).process(ctx)
    (line,) = ctx.contours
    assert line.area_px == 0.0 and line.center == (25.0, 20.5)


def test_runner_profiles_every_stage() -> None:
    text = ("version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]]]}\n"
            "  - contours: {keep: largest}\n  - emit: {label: red}\n")
    runner = PipelineRunner(load_pipeline_text(text, "x.yaml", Path(".")), profile=True)
    image = np.zeros((60, 60, 3), np.uint8)
    image[10:40, 20:50] = (0, 0, 255)
    detections = runner.process(Frame("x", 0, None, image))
    assert [(d.label, d.bbox) for d in detections] == [("red", (20, 10, 30, 30))]
    assert [t.calls for t in runner.timings] == [1, 1, 1]
    assert all(t.seconds > 0 for t in runner.timings)
