"""The window stages on drawn walls with known geometry: `merge_panes` joins the panes of one
window and nothing else, `frame_edges` finds the outer edge of a frame the mask missed and
leaves a region alone where there is no frame, and `intensity_mask`'s bright factor follows
the exposure."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from aerovis.frame import Frame
from aerovis.stages.base import FrameContext, StageSetup
from aerovis.stages.classify import Classify, ClassifyParams, opened_core, rectangularity
from aerovis.stages.contours import Contours, ContoursParams, blob_from_contour
from aerovis.stages.filters import Gray, GrayParams
from aerovis.stages.frames import FrameEdges, FrameEdgesParams, consistent, frame_step
from aerovis.stages.intensity import IntensityMask, IntensityMaskParams
from aerovis.stages.panes import MergePanes, MergePanesParams

SETUP = StageSetup(base_dir=Path("."))
WALL = (172, 184, 190)
GLASS = (60, 52, 45)


def _wall(rng: np.random.Generator, brick: bool = False) -> np.ndarray:
    """A 480x640 wall with sensor noise; brick: courses of shaded bricks and mortar (the head
    joints fall 10 px off the windows' sides here; a joint lined up with a frame's edge is
    left to the rendered facades)."""
    image = np.empty((480, 640, 3), np.float32)
    image[:] = WALL
    if brick:
        image[:] = (62, 80, 152)
        for row in range(0, 480, 24):
            offset = 10 if (row // 24) % 2 == 0 else 50
            for col in range(-80 + offset, 640, 80):
                image[row:row + 20, max(col, 0):col + 76] *= rng.uniform(0.8, 1.2)
            image[row + 20:row + 24] = (158, 166, 172)
        for row in range(0, 480, 24):
            offset = 10 if (row // 24) % 2 == 0 else 50
            for col in range(-80 + offset, 640, 80):
                image[row:row + 20, max(col + 76, 0):col + 80] = (158, 166, 172)
    image += rng.normal(0, 1.5, image.shape).astype(np.float32)
    return image


def _window(image: np.ndarray, box: tuple[int, int, int, int], frame_px: int,
            frame_colour: tuple[int, int, int], bars: str = "cross", bar_px: int = 8) -> None:
    """Frame, glass and bars (none, mullion, transom, cross) in the [x, y, w, h] box."""
    x, y, w, h = box
    image[y:y + h, x:x + w] = frame_colour
    gx, gy, gw, gh = x + frame_px, y + frame_px, w - 2 * frame_px, h - 2 * frame_px
    image[gy:gy + gh, gx:gx + gw] = GLASS
    if bars in ("mullion", "cross"):
        mid = gx + gw // 2
        image[gy:gy + gh, mid - bar_px // 2:mid + bar_px // 2] = frame_colour
    if bars in ("transom", "cross"):
        mid = gy + int(0.4 * gh)
        image[mid - bar_px // 2:mid + bar_px // 2, gx:gx + gw] = frame_colour


def _glass_regions(image: np.ndarray) -> FrameContext:
    """Context with the dark regions (the panes) as contours."""
    picture = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    ctx = FrameContext(frame=Frame("test", 0, None, picture), image=picture)
    gray = cv2.cvtColor(picture, cv2.COLOR_BGR2GRAY)
    ctx.mask = cv2.threshold(gray, 0.6 * float(np.median(gray)), 255, cv2.THRESH_BINARY_INV)[1]
    Contours(ContoursParams(min_area_px=200), SETUP).process(ctx)
    return ctx


def _merge(ctx: FrameContext) -> FrameContext:
    MergePanes(MergePanesParams(), SETUP).process(ctx)
    return ctx


@pytest.mark.parametrize("bars", ["mullion", "cross"])
@pytest.mark.parametrize("bar_px", [4, 9, 14])
def test_panes_of_one_window_merge_into_its_glass(bars: str, bar_px: int) -> None:
    image = _wall(np.random.default_rng(bar_px))
    _window(image, (200, 100, 240, 300), 16, (210, 214, 216), bars, bar_px)
    ctx = _glass_regions(image)
    assert len(ctx.contours) == (2 if bars == "mullion" else 4)
    (merged,) = _merge(ctx).contours
    assert np.allclose(merged.bbox, (216, 116, 208, 268), atol=1)


def test_two_windows_side_by_side_stay_two() -> None:
    """A narrow strip of plain wall between two frames: frame, wall and frame across it."""
    image = _wall(np.random.default_rng(1))
    _window(image, (100, 100, 180, 260), 14, (60, 70, 90), "none")
    _window(image, (300, 100, 180, 260), 14, (60, 70, 90), "none")
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 2
    assert len(_merge(ctx).contours) == 2


def test_two_windows_in_brick_stay_two() -> None:
    """Two windows whose frames the mask took whole, a brick pier between them: the gap is
    flat across (its medians along it are brick) but not along it."""
    image = _wall(np.random.default_rng(2), brick=True)
    _window(image, (100, 100, 180, 260), 14, (40, 44, 48), "none")
    _window(image, (296, 100, 180, 260), 14, (40, 44, 48), "none")
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 2
    assert len(_merge(ctx).contours) == 2


def test_a_hole_beside_a_window_is_not_merged() -> None:
    image = _wall(np.random.default_rng(3))
    _window(image, (100, 100, 180, 260), 14, (210, 214, 216), "mullion")
    cv2.fillPoly(image, [np.array([[300, 200], [380, 150], [420, 260], [330, 330]])], GLASS)
    ctx = _glass_regions(image)
    assert len(_merge(ctx).contours) == 2


def test_a_small_window_under_a_wide_one_stays_apart() -> None:
    """Two windows whose frames the mask took whole, the small one centred under the wide
    one, the wall between them shaded by the upper sill: flat and unlike the wall around, so
    only the spans tell them apart (the small one lines up with the wide one on its own side
    only)."""
    image = _wall(np.random.default_rng(4))
    _window(image, (100, 60, 300, 200), 14, (40, 44, 48), "none")
    _window(image, (190, 290, 120, 150), 14, (40, 44, 48), "none")
    image[260:290, 100:400] *= 0.85  # the sill's shadow
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 2
    regions = list(ctx.contours)
    assert len(_merge(ctx).contours) == 1  # what min_overlap alone does
    ctx.contours = regions
    MergePanes(MergePanesParams(min_span_share=0.7), SETUP).process(ctx)
    assert len(ctx.contours) == 2


def test_one_pane_above_two_still_merges_with_a_span_share() -> None:
    """A transom with a mullion below it: the upper pane spans both lower ones, which merge
    first; their box then spans the upper pane's."""
    image = _wall(np.random.default_rng(5))
    _window(image, (200, 100, 240, 300), 16, (210, 214, 216), "none")
    gx, gy, gw, gh = 216, 116, 208, 268
    transom = gy + int(0.35 * gh)
    image[transom - 4:transom + 4, gx:gx + gw] = (210, 214, 216)
    image[transom:gy + gh, gx + gw // 2 - 4:gx + gw // 2 + 4] = (210, 214, 216)
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 3
    MergePanes(MergePanesParams(min_span_share=0.7), SETUP).process(ctx)
    (merged,) = ctx.contours
    assert np.allclose(merged.bbox, (gx, gy, gw, gh), atol=1)


def test_three_tall_panes_merge_though_a_bar_is_wide_for_two_of_them() -> None:
    """Three narrow panes of a tall window, two mullions 7 % of its width: a bar is 13 % of
    the width of the two panes beside it, wider than `max_gap_fraction` allows across, but
    small next to their height, the larger side of the pair."""
    image = _wall(np.random.default_rng(15))
    _window(image, (200, 60, 200, 360), 12, (210, 214, 216), "none")
    gx, gy, gw, gh = 212, 72, 176, 336
    pane = (gw - 2 * 14) // 3
    for left in (gx + pane, gx + 2 * pane + 14):
        image[gy:gy + gh, left:left + 14] = (210, 214, 216)
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 3
    widest_pair = 2 * pane + 14
    assert MergePanesParams().max_gap_fraction * widest_pair < 14  # too wide across alone
    (merged,) = _merge(ctx).contours
    assert np.allclose(merged.bbox, (gx, gy, gw, gh), atol=1)


def test_a_pane_in_the_box_of_three_the_mask_joined_completes_the_window() -> None:
    """Four panes whose bars are shaded as dark as the glass below and left of the cross:
    the mask joins three panes into an L, far from rectangular, and finds the fourth alone
    in the L's box. Together they are one window, the glass with its bars."""
    image = _wall(np.random.default_rng(16))
    _window(image, (200, 100, 240, 300), 16, (210, 214, 216), "cross", 10)
    gx, gy, gw, gh = 216, 116, 208, 268
    mid_x, mid_y = gx + gw // 2, gy + int(0.4 * gh)
    image[mid_y + 5:gy + gh, mid_x - 5:mid_x + 5] = GLASS  # the mullion below the transom
    image[mid_y - 5:mid_y + 5, gx:mid_x - 5] = GLASS  # the transom's left half
    ctx = _glass_regions(image)
    assert sorted(rectangularity(b) >= 0.8 for b in ctx.contours) == [False, True]
    (window,) = _merge(ctx).contours
    assert np.allclose(window.bbox, (gx, gy, gw, gh), atol=2), window.bbox


def test_a_hole_whose_box_holds_a_pane_stays_apart() -> None:
    """A ragged hole and a small window in the corner of its box: together they cover too
    little of that box to be one window's glass."""
    image = _wall(np.random.default_rng(17))
    cv2.fillPoly(image, [np.array([[150, 120], [420, 100], [300, 260], [170, 420]])], GLASS)
    _window(image, (330, 300, 80, 100), 10, (210, 214, 216), "none")
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 2
    assert len(_merge(ctx).contours) == 2


def _frames(ctx: FrameContext, **params: float) -> FrameContext:
    FrameEdges(FrameEdgesParams(**params), SETUP).process(ctx)
    return ctx


@pytest.mark.parametrize("frame_colour", [(150, 160, 166), (200, 206, 210), (90, 110, 140)])
@pytest.mark.parametrize("brick", [False, True])
def test_frame_edges_reach_the_outer_frame(frame_colour: tuple[int, int, int],
                                           brick: bool) -> None:
    """Frames near the wall's own brightness, darker or lighter, on plaster or brick."""
    image = _wall(np.random.default_rng(4), brick=brick)
    _window(image, (200, 90, 240, 300), 18, frame_colour, "cross", 10)
    (region,) = _frames(_merge(_glass_regions(image))).contours
    assert np.allclose(region.bbox, (200, 90, 240, 300), atol=1), region.bbox
    assert region.area_px == pytest.approx(240 * 300, rel=0.02)


def test_a_region_that_holds_its_frame_keeps_its_size() -> None:
    """A dark frame already in the mask: beyond it is wall, so nothing grows."""
    image = _wall(np.random.default_rng(5))
    _window(image, (200, 90, 240, 300), 18, (40, 40, 44), "cross", 10)
    (region,) = _frames(_glass_regions(image)).contours
    assert np.allclose(region.bbox, (200, 90, 240, 300), atol=1), region.bbox
    assert region.area_px == pytest.approx(240 * 300, rel=0.01)


def test_a_region_holding_its_frame_in_notches_reaches_the_frames_edge() -> None:
    """The mask took a dark frame with glass, but lost the top band of the frame's left
    third (8 px): the top side is straight at the frame's edge, not tilted across (a tilt
    is what the wall's yaw is read from)."""
    image = _wall(np.random.default_rng(15))
    _window(image, (200, 90, 240, 300), 18, (40, 40, 44), "none")
    picture = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    ctx = FrameContext(frame=Frame("test", 0, None, picture), image=picture)
    outline = np.array([[200, 98], [280, 98], [284, 94], [330, 94], [332, 90], [439, 90],
                        [439, 389], [200, 389]], np.int32)
    ctx.contours = [blob_from_contour(outline.reshape(-1, 1, 2))]
    (region,) = _frames(ctx).contours
    top_corners = sorted(region.points.reshape(-1, 2).tolist(), key=lambda pt: pt[1])[:2]
    assert all(abs(y - 89.5) <= 1 for _, y in top_corners), top_corners
    assert np.allclose(region.bbox, (200, 90, 240, 300), atol=1), region.bbox
    assert region.area_px == pytest.approx(240 * 300, rel=0.01)


def test_a_lone_step_beyond_one_side_is_not_a_frame() -> None:
    """A dark region with a wall of another colour 40 px to its left: one side only."""
    image = _wall(np.random.default_rng(6))
    image[:, :160] = (120, 130, 140)
    image[100:400, 200:440] = GLASS
    (region,) = _frames(_glass_regions(image)).contours
    assert np.allclose(region.bbox, (200, 100, 240, 300), atol=1), region.bbox


def test_panes_whose_frames_meet_across_a_bar_like_the_wall_are_one_window() -> None:
    """A frame 3 levels darker than the wall (a dark frame on dark brick): the bar between
    the panes looks like a strip of wall to `merge_panes`, but each pane's frame search
    crosses it, and two windows' frames cannot overlap."""
    image = _wall(np.random.default_rng(11))
    frame = tuple(c - 3 for c in WALL)
    _window(image, (200, 90, 200, 300), 16, frame, "transom", 12)
    ctx = _merge(_glass_regions(image))
    assert len(ctx.contours) == 2  # the bar is not taken for one
    (region,) = _frames(ctx).contours
    assert np.allclose(region.bbox, (200, 90, 200, 300), atol=1), region.bbox
    assert region.area_px == pytest.approx(200 * 300, rel=0.02)
    assert len(_frames(_merge(_glass_regions(image)), join_met_frames=False).contours) == 2


def test_windows_whose_frames_do_not_meet_stay_two() -> None:
    """The same frames, two windows one above the other with 10 px of wall between them."""
    image = _wall(np.random.default_rng(12))
    frame = tuple(c - 3 for c in WALL)
    _window(image, (200, 40, 200, 180), 16, frame, "none")
    _window(image, (200, 230, 200, 180), 16, frame, "none")
    boxes = sorted(r.bbox for r in _frames(_merge(_glass_regions(image))).contours)
    assert len(boxes) == 2, boxes
    for box, truth in zip(boxes, [(200, 40, 200, 180), (200, 230, 200, 180)], strict=True):
        assert np.allclose(box, truth, atol=1), boxes


def _bitten_window(rng: np.random.Generator) -> np.ndarray:
    """A window whose glass reflects the sky in its upper right corner, as light as the wall:
    the dark mask takes the glass with a bite out of it, too ragged for a window."""
    image = _wall(rng)
    _window(image, (200, 90, 220, 280), 16, (214, 220, 224), "none")
    cv2.ellipse(image, (404, 106), (110, 90), 0, 0, 360, WALL, -1)
    image[90:106, 200:420] = (214, 220, 224)  # the frame's top and right stay whole
    image[90:370, 404:420] = (214, 220, 224)
    return image


def test_glass_with_a_bite_out_of_it_is_its_window_when_a_frame_shows_all_round() -> None:
    ctx = _merge(_glass_regions(_bitten_window(np.random.default_rng(13))))
    (region,) = ctx.contours
    assert rectangularity(region) < 0.95
    (window,) = _frames(ctx, min_hull_fill=0.85, min_bitten_frame_sides=4).contours
    assert np.allclose(window.bbox, (200, 90, 220, 280), atol=1), window.bbox
    assert window.area_px == pytest.approx(220 * 280, rel=0.02)
    (left,) = _frames(_merge(_glass_regions(_bitten_window(np.random.default_rng(13)))),
                      min_hull_fill=0.85).contours
    assert left.area_px < 0.8 * 220 * 280  # without it: the ragged glass, a hole


def test_a_hole_fitting_its_rectangle_is_no_bitten_window() -> None:
    """A jagged dark hole on plaster: beyond its rectangle's sides is wall, not a frame."""
    image = _wall(np.random.default_rng(14))
    cv2.fillPoly(image, [np.array([[220, 100], [400, 92], [420, 250], [380, 372], [214, 360],
                                   [236, 230]])], GLASS)
    ctx = _glass_regions(image)
    (before,) = ctx.contours
    (after,) = _frames(ctx, min_bitten_frame_sides=3).contours
    assert after.bbox == before.bbox and after.area_px == before.area_px


def test_frame_step_refuses_slow_shading() -> None:
    ramp = np.linspace(150, 190, 60, dtype=np.float32)[:, None].repeat(3, axis=1)
    assert frame_step(ramp, np.ones(60, np.float32), FrameEdgesParams(), 8) is None
    step = np.full((60, 3), 190.0, np.float32)
    step[:20] = 150.0
    assert frame_step(step, np.ones(60, np.float32), FrameEdgesParams(), 8) == \
        pytest.approx(19.5, abs=0.01)


def test_bright_factor_follows_the_exposure() -> None:
    """The same wall at a fifth of the light: a factor finds the white frame, an offset of
    20 levels does not."""
    image = _wall(np.random.default_rng(7))
    _window(image, (250, 90, 120, 160), 12, (235, 238, 240), "none")
    dim = image / 5
    for picture, found in ((image, True), (dim, True)):
        gray = cv2.cvtColor(np.clip(picture + 0.5, 0, 255).astype(np.uint8),
                            cv2.COLOR_BGR2GRAY)
        ctx = FrameContext(frame=Frame("t", 0, None, gray), image=gray, gray=gray)
        params = IntensityMaskParams(dark=None, bright={"factor": 1.1, "offset": 0,
                                                        "weak_factor": 1.04})
        IntensityMask(params, SETUP).process(ctx)
        assert (ctx.mask[100, 300] > 0) == found
    gray = cv2.cvtColor(np.clip(dim + 0.5, 0, 255).astype(np.uint8), cv2.COLOR_BGR2GRAY)
    ctx = FrameContext(frame=Frame("t", 0, None, gray), image=gray, gray=gray)
    IntensityMask(IntensityMaskParams(dark=None, bright={}), SETUP).process(ctx)
    assert ctx.mask[100, 300] == 0


def _haze(image: np.ndarray, amount: float = 0.45) -> np.ndarray:
    """The picture seen through haze: every pixel blended towards a pale airlight."""
    return image * (1 - amount) + np.float32([205, 200, 192]) * amount


def _dark_mask(image: np.ndarray, local: bool) -> np.ndarray:
    gray = cv2.cvtColor(np.clip(image + 0.5, 0, 255).astype(np.uint8), cv2.COLOR_BGR2GRAY)
    ctx = FrameContext(frame=Frame("t", 0, None, gray), image=gray, gray=gray)
    dark = {"factor": 0.6, "weak_factor": 0.85, **({"local": {}} if local else {})}
    IntensityMask(IntensityMaskParams(dark=dark), SETUP).process(ctx)
    return ctx.mask


def test_glass_lifted_by_haze_stands_out_from_a_smooth_wall() -> None:
    """Haze lifts lightly reflecting glass above 0.6 of the wall: the global threshold loses
    it; `local` finds it, out to the edge of the glass."""
    image = _wall(np.random.default_rng(11))
    _window(image, (200, 120, 200, 240), 12, (226, 229, 231), "none")
    image[132:348, 212:388] += 45  # the glass reflects some sky
    hazy = _haze(image)
    assert not _dark_mask(hazy, local=False)[200:300, 250:350].any()
    mask = _dark_mask(hazy, local=True)
    glass = mask[120:360, 200:400] > 0
    assert abs(int(glass.sum()) - 176 * 216) <= 0.03 * 176 * 216
    assert not mask[:100].any() and not mask[380:].any()


def test_a_dark_brick_does_not_stand_out_from_the_bricks_around_it() -> None:
    """A brick burnt to 0.65 of its neighbours passes the weak threshold, and `local` leaves
    it out: the bricks and joints around it vary as much."""
    rng = np.random.default_rng(12)
    image = _wall(rng, brick=True)
    image[168:188, 250:326] *= 0.62  # one over-burnt brick, within a course
    gray = cv2.cvtColor(np.clip(image + 0.5, 0, 255).astype(np.uint8), cv2.COLOR_BGR2GRAY)
    reference = float(np.percentile(gray[::4, ::4], 25))
    brick = float(np.median(gray[168:188, 250:326]))
    assert 0.6 * reference < brick < 0.85 * reference  # weak, not dark
    assert not _dark_mask(image, local=True)[168:188, 250:326].any()


def test_small_panes_are_kept_until_merged_then_small_regions_dropped() -> None:
    """Panes under the area limit join their window; a lone small region is dropped after."""
    image = _wall(np.random.default_rng(13))
    _window(image, (100, 100, 90, 80), 8, (226, 229, 231), "cross", bar_px=6)
    image[300:330, 400:430] = GLASS  # a small dark patch of its own
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 5
    MergePanes(MergePanesParams(min_area_px=1500), SETUP).process(ctx)
    (window,) = ctx.contours
    assert window.bbox[0] < 110 and window.bbox[2] > 70


@pytest.mark.parametrize(("channel", "expected"), [("luma", 98), ("max", 152), ("min", 62)])
def test_gray_channels(channel: str, expected: int) -> None:
    image = np.full((4, 4, 3), (62, 80, 152), np.uint8)  # red brick
    ctx = FrameContext(frame=Frame("t", 0, None, image), image=image)
    Gray(GrayParams(channel=channel), SETUP).process(ctx)
    assert ctx.gray.shape == (4, 4) and abs(int(ctx.gray[0, 0]) - expected) <= 1


BAD_PARAMS = [
    ("frame_edges: {max_frame_fraction: 2}", "max_frame_fraction"),
    ("frame_edges: {min_contrast_levels: 0}", "min_contrast_levels"),
    ("merge_panes: {max_gap_fraction: -0.1}", "max_gap_fraction"),
    ("merge_panes: {gap_px: 3}", "unknown key 'gap_px'"),
    ("intensity_mask: {bright: {factor: 1.1, weak_factor: 1.2}}", "weak_factor must be <="),
    ("intensity_mask: {dark: {local: {}}}", "local needs weak_factor"),
    ("intensity_mask: {dark: {weak_factor: 0.9, local: {ring_px: 0}}}", "ring_px"),
    ("merge_panes: {min_area_px: -1}", "min_area_px"),
    ("merge_panes: {min_span_share: 1.5}", "min_span_share"),
    ("merge_panes: {min_side_contrast_levels: -1}", "min_side_contrast_levels"),
    ("metric_area: {min_side_m: 0, optional: true}", "min_side_m: must be > 0.0"),
    ("gray: {channel: value}", "channel"),
]


@pytest.mark.parametrize(("stage", "message"), BAD_PARAMS)
def test_bad_window_stage_parameters_exit_2_with_one_line(cli, tmp_path: Path, stage: str,
                                                          message: str) -> None:
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(f"version: 1\nstages:\n  - gray\n  - {stage}\n  - emit\n")
    result = cli("validate", pipeline)
    assert result.code == 2, result.stderr
    assert message in result.stderr and result.stderr.count("\n") == 1
    assert "Traceback" not in result.stderr


def test_a_side_shaded_to_the_walls_colour_takes_the_width_the_others_show() -> None:
    """The top of the frame lit to within two levels of the wall: no edge of its own to go
    by, but near the width the other three sides show there is a faint one."""
    image = _wall(np.random.default_rng(8))
    _window(image, (200, 90, 240, 300), 18, (150, 160, 166), "none")
    image[90:108, 200:440] = np.float32(WALL) + 1.2
    image[90:108, 200:440] += np.random.default_rng(9).normal(0, 1.5, (18, 240, 3))
    (region,) = _frames(_glass_regions(image)).contours
    assert np.allclose(region.bbox, (200, 90, 240, 300), atol=1), region.bbox
    without = _frames(_glass_regions(image), min_contrast_levels=50).contours[0]
    assert without.bbox[1] > 100  # with no side found, nothing is guessed


def test_the_middle_pane_of_a_hazy_window_stands_out_from_its_bars() -> None:
    """Three hazy panes a thin bar apart: the ring around the middle one is mostly the panes
    beside it, as dark as itself; measured against its bars and frame alone, it stands out
    like the others, so all three are found (not two panes a window apart)."""
    image = _wall(np.random.default_rng(14))
    _window(image, (200, 100, 178, 260), 12, (226, 229, 231), "none")
    image[112:348, 212:366] += 45  # the glass reflects some sky
    for bar in (262, 314):  # two mullions, 3 px wide: three panes of 50 px
        image[112:348, bar:bar + 3] = (226, 229, 231)
    mask = _dark_mask(_haze(image), local=True)
    for left in (212, 265, 317):
        pane = mask[112:348, left:left + 49] > 0
        assert pane.mean() > 0.95, left
    assert not mask[:90].any() and not mask[370:].any()


def test_four_panes_on_a_turned_wall_merge_into_one_window() -> None:
    """On a turned wall the panes are trapezoids of different heights: once three have
    merged, the box of the three overlaps the fourth pane's, which reaches above it, so the
    boxes neither line up nor hold one another; the fourth pane still lines up with its
    neighbour across a bar, and joins."""
    image = _wall(np.random.default_rng(15))
    frame = (90, 110, 140)
    outer = np.array([[200, 100], [420, 112], [420, 388], [200, 400]], np.int32)
    cv2.fillPoly(image, [outer], frame)
    panes = [  # top left reaches 4 px above the top right, as the wall recedes to the right
        [[216, 116], [302, 120], [302, 210], [216, 210]],
        [[314, 122], [404, 126], [404, 210], [314, 210]],
        [[216, 222], [302, 222], [302, 382], [216, 384]],
        [[314, 222], [404, 222], [404, 374], [314, 376]],
    ]
    for pane in panes:
        cv2.fillPoly(image, [np.array(pane, np.int32)], GLASS)
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 4
    (window,) = _merge(ctx).contours
    x, y, w, h = window.bbox
    assert x <= 217 and y <= 117 and x + w >= 404 and y + h >= 383


def test_a_pane_a_dark_brick_touched_still_joins_its_window() -> None:
    """A dark brick lying across the frame and touching a small pane makes the pane's
    region far from rectangular; opened away (`trim_fraction`), the pane joins the others
    and the brick is gone."""
    image = _wall(np.random.default_rng(16))
    _window(image, (200, 100, 120, 100), 10, (226, 229, 231), "cross", bar_px=6)
    image[103:111, 190:217] = GLASS  # across the top left corner, into the pane's top
    plain = MergePanes(MergePanesParams(), SETUP)
    ctx = _glass_regions(image)
    plain.process(ctx)
    assert len(ctx.contours) > 1
    ctx = _glass_regions(image)
    MergePanes(MergePanesParams(trim_fraction=0.25), SETUP).process(ctx)
    (window,) = ctx.contours
    assert np.allclose(window.bbox, (210, 110, 100, 80), atol=2), window.bbox


def test_a_ragged_pane_inside_a_merged_window_joins_it() -> None:
    """A pane that reflects the sky over most of it leaves a ragged dark part in the mask;
    inside the box of the window's other panes, it is glass of that window: one rectangle."""
    image = _wall(np.random.default_rng(17))
    _window(image, (200, 100, 240, 300), 16, (226, 229, 231), "cross", bar_px=10)
    # The top left pane (216..315 x 116..218) is bright but for a ragged dark triangle.
    image[116:218, 216:315] = (170, 170, 170)
    cv2.fillPoly(image, [np.array([[240, 116], [315, 116], [315, 218], [290, 218]])], GLASS)
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 4
    (window,) = _merge(ctx).contours
    x, y, w, h = window.bbox
    assert x <= 217 and y <= 117 and x + w >= 423 and y + h >= 383, window.bbox


def _region(mask: np.ndarray, picture: np.ndarray) -> FrameContext:
    ctx = FrameContext(frame=Frame("test", 0, None, picture), image=picture)
    ctx.mask = mask
    Contours(ContoursParams(min_area_px=200), SETUP).process(ctx)
    return ctx


@pytest.mark.parametrize("leak_fraction", [None, 0.15])
def test_a_region_that_leaked_onto_bricks_ends_at_its_frame(
        leak_fraction: float | None) -> None:
    """A colour mask took a pale frame with some bricks and joints along it: the region's
    ragged outline reaches 4 to 14 px onto the wall. Read from the wall inward, the frame is
    the first smooth run of another colour; the sides move in to it (`max_leak_fraction`),
    and stay out without it."""
    rng = np.random.default_rng(18)
    image = np.empty((480, 640, 3), np.float32)
    image[:] = (158, 166, 172)  # mortar
    for row in range(0, 480, 24):  # courses of shaded bricks, head joints anywhere
        for col in range(-int(rng.integers(0, 80)), 640, 80):
            image[row:row + 20, max(col, 0):max(col + 76, 0)] = \
                np.float32((62, 80, 152)) * rng.uniform(0.8, 1.2)
    image *= rng.normal(1.0, 0.08, image.shape[:2])[..., None]  # the bricks' rough surface
    image += rng.normal(0, 1.5, image.shape).astype(np.float32)
    _window(image, (200, 104, 160, 220), 14, (200, 186, 150), "mullion", 8)
    picture = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    mask = np.zeros(picture.shape[:2], np.uint8)
    mask[98:331, 193:367] = 255  # the frame and 6 or 7 px of wall around it
    for x0 in range(193, 367, 30):  # ragged: bites and bumps along the top and bottom
        mask[90:98, x0:x0 + 12] = 255
        mask[98:101, x0 + 15:x0 + 24] = 0
        mask[328:331, x0:x0 + 10] = 0
    for y0 in range(98, 331, 40):  # and along the sides
        mask[y0:y0 + 14, 185:193] = 255
        mask[y0 + 20:y0 + 30, 364:367] = 0
    ctx = _region(mask, picture)
    (region,) = _frames(ctx, max_texture_ratio=1.0, min_hull_fill=0.85,
                        max_leak_fraction=leak_fraction).contours
    _, _, w, h = region.bbox
    if leak_fraction is None:
        assert w * h > 1.1 * 160 * 220, region.bbox
    else:
        assert np.allclose(region.bbox, (200, 104, 160, 220), atol=2), region.bbox
        assert region.area_px == pytest.approx(160 * 220, rel=0.03)


# --- light that changes across the wall, frames the mask took only in part -------------------

def _sunlit_band(rng: np.random.Generator) -> np.ndarray:
    """A plain wall with a soft band of sunlight across its middle rows (14 levels brighter
    at y = 240, fading over about 80 px either way)."""
    image = _wall(rng)
    rows = np.arange(480, dtype=np.float32)
    image += (14.0 * np.exp(-((rows - 240.0) ** 2) / (2 * 80.0**2)))[:, None, None]
    return image


def test_two_windows_in_a_band_of_sunlight_stay_two() -> None:
    """Two dark-framed windows 30 px apart inside the band: the strip between them is the
    wall in its own rows, but brighter than the ring all around the pair (whose rows reach
    out of the band) by more than a bar's contrast."""
    image = _sunlit_band(np.random.default_rng(21))
    _window(image, (100, 140, 150, 200), 14, (40, 40, 44), "none")
    _window(image, (280, 120, 200, 240), 14, (40, 40, 44), "none")
    # The premise: the ring alone takes the strip for a bar.
    assert len(_merge(_glass_regions(image)).contours) == 1
    ctx = _glass_regions(image)
    MergePanes(MergePanesParams(min_side_contrast_levels=3), SETUP).process(ctx)
    boxes = sorted(r.bbox for r in ctx.contours)
    assert np.allclose(boxes, [(100, 140, 150, 200), (280, 120, 200, 240)], atol=1), boxes


def test_the_bar_of_a_window_in_a_band_of_sunlight_still_merges() -> None:
    """The side check leaves a real bar alone: lighter than the wall in its own rows too."""
    image = _sunlit_band(np.random.default_rng(22))
    _window(image, (200, 100, 240, 300), 16, (214, 220, 224), "mullion", 10)
    ctx = _glass_regions(image)
    assert len(ctx.contours) == 2
    MergePanes(MergePanesParams(min_side_contrast_levels=3), SETUP).process(ctx)
    (merged,) = ctx.contours
    assert np.allclose(merged.bbox, (216, 116, 208, 268), atol=1), merged.bbox


def _half_framed(rng: np.random.Generator) -> tuple[np.ndarray, FrameContext]:
    """A four-pane window in a grey frame whose lower part the mask took with its glass (the
    shaded lower half, as dark as a threshold), and only the glass of the upper panes."""
    image = _wall(rng)
    _window(image, (200, 90, 160, 220), 18, (150, 154, 158), "cross", 8)
    picture = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    ctx = FrameContext(frame=Frame("test", 0, None, picture), image=picture)
    lower = np.array([[200, 185], [359, 185], [359, 309], [200, 309]], np.int32)
    left = np.array([[218, 108], [275, 108], [275, 176], [218, 176]], np.int32)
    right = np.array([[284, 108], [341, 108], [341, 176], [284, 176]], np.int32)
    ctx.contours = [blob_from_contour(p.reshape(-1, 1, 2)) for p in (lower, left, right)]
    return image, ctx


def test_panes_merged_with_part_of_their_frame_are_the_whole_window() -> None:
    """The merged panes' hull cuts the frame's upper corners; their rectangle holds the
    frame on three sides, and the frame beyond the fourth (of the same width and colour)
    is found there: one window the size of its frame."""
    _, ctx = _half_framed(np.random.default_rng(23))
    _merge(ctx)
    (merged,) = ctx.contours
    assert rectangularity(merged) > 0.99  # the rectangle, not the hull
    (window,) = _frames(ctx).contours
    assert np.allclose(window.bbox, (200, 90, 160, 220), atol=1), window.bbox
    assert window.area_px == pytest.approx(160 * 220, rel=0.02)


def test_a_frame_beyond_a_side_must_match_the_frame_held_elsewhere() -> None:
    """The same region, but above it a wall-coloured band and then a darker course: no
    frame of the others' colour beyond the top, so the top stays at the glass."""
    image, _ = _half_framed(np.random.default_rng(24))
    image[90:108, 218:342] = WALL  # the upper frame painted out
    image[72:90, 200:360] = (90, 96, 104)  # a dark band the width of a frame beyond it
    picture = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    _, ctx = _half_framed(np.random.default_rng(24))
    ctx.frame, ctx.image = Frame("test", 0, None, picture), picture
    (window,) = _frames(_merge(ctx)).contours
    assert abs(window.bbox[1] - 108) <= 1, window.bbox


def test_a_notch_down_to_the_glass_still_reads_the_frames_outer_edge() -> None:
    """A region holding its light frame (lighter than the wall, as a bright mask takes it)
    lost the outer 6 px of the frame's bottom, and along its left third all of it, down to
    the glass: there the first edge is glass to frame, the last frame to wall. The bottom
    side is straight at the frame's outer edge, not tilted across (a tilt is what the
    wall's yaw is read from)."""
    image = _wall(np.random.default_rng(25))
    _window(image, (200, 90, 240, 300), 18, (214, 220, 224), "none")
    picture = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    ctx = FrameContext(frame=Frame("test", 0, None, picture), image=picture)
    outline = np.array([[200, 90], [439, 90], [439, 383], [290, 383], [284, 371],
                        [200, 371]], np.int32)
    ctx.contours = [blob_from_contour(outline.reshape(-1, 1, 2))]
    (region,) = _frames(ctx).contours
    bottom = sorted(region.points.reshape(-1, 2).tolist(), key=lambda pt: -pt[1])[:2]
    assert all(abs(y - 389.5) <= 1 for _, y in bottom), bottom
    assert region.area_px == pytest.approx(240 * 300, rel=0.01)


def test_a_strip_of_wall_up_to_the_next_window_is_no_missing_frame() -> None:
    """A region holding its light frame, 24 px of wall above another window's dark frame:
    beyond its bottom a flat run as wide as its frame steps to a dark colour, but the run
    is the wall's colour just outside its other sides, not its frame's."""
    image = _wall(np.random.default_rng(26))
    _window(image, (200, 40, 200, 180), 18, (214, 220, 224), "none")
    _window(image, (200, 244, 200, 180), 18, (40, 40, 44), "none")
    picture = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    ctx = FrameContext(frame=Frame("test", 0, None, picture), image=picture)
    outline = np.array([[200, 40], [399, 40], [399, 219], [200, 219]], np.int32)
    ctx.contours = [blob_from_contour(outline.reshape(-1, 1, 2))]
    (region,) = _frames(ctx).contours
    assert np.allclose(region.bbox, (200, 40, 200, 180), atol=1), region.bbox


def test_two_steps_that_disagree_are_no_frame() -> None:
    """Steps on two sides a factor of ten apart (a hole's lit side 50 px beyond a window, a
    JPEG block 4 px beyond another side): neither is kept, as a lone step is not; steps
    that agree are kept and an outlier among them dropped."""
    assert consistent([51.5, None, None, 4.5]) == [None] * 4
    assert consistent([14.0, 15.0, None, 40.0]) == [14.0, 15.0, None, None]
    assert consistent([None, 12.0, None, None]) == [None] * 4


def test_a_window_with_brick_along_its_frame_is_still_a_window_by_its_core() -> None:
    def region(draw) -> object:
        mask = np.zeros((240, 320), np.uint8)
        draw(mask)
        (contour,), _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        blob = blob_from_contour(contour)
        corners = cv2.approxPolyDP(contour, 0.02 * cv2.arcLength(contour, True), True)
        blob.extra["vertices"] = len(corners)
        return blob

    def leaky(mask: np.ndarray) -> None:  # a window and two bricks the mask took beside it
        cv2.rectangle(mask, (100, 60), (179, 179), 255, -1)
        cv2.rectangle(mask, (180, 70), (199, 77), 255, -1)
        cv2.rectangle(mask, (70, 150), (99, 157), 255, -1)

    def broken(mask: np.ndarray) -> None:  # a hole knocked through: ragged at every scale
        outline = np.array([[100, 60], [150, 50], [190, 90], [175, 140], [200, 185],
                            [130, 175], [95, 130]], np.int32)
        cv2.fillPoly(mask, [outline], 255)

    window, hole = region(leaky), region(broken)
    assert window.extra["vertices"] > 5 and rectangularity(window) < 0.85  # a hole by outline
    hole_core = opened_core(hole, 0.2)
    assert hole_core is not None and rectangularity(hole_core) < 0.85
    core = opened_core(window, 0.2)
    assert core is not None and core.extra["vertices"] == 4 and rectangularity(core) > 0.95
    rules = [{"label": "window", "vertices": [4, 5], "min_rectangularity": 0.85},
             {"label": "window", "vertices": [4, 5], "min_rectangularity": 0.85,
              "open_fraction": 0.2}]
    outline_only = Classify(ClassifyParams(rules=rules[:1], default="hole"), SETUP)
    with_core = Classify(ClassifyParams(rules=rules, default="hole"), SETUP)
    for stage, labels in ((outline_only, ["hole", "hole"]), (with_core, ["window", "hole"])):
        ctx = FrameContext(frame=Frame("f", 0, None, np.zeros((240, 320, 3), np.uint8)),
                           image=np.zeros((240, 320, 3), np.uint8))
        ctx.contours = [region(leaky), region(broken)]
        stage.process(ctx)
        assert [b.label for b in ctx.contours] == labels
    assert "polygons" not in Classify(ClassifyParams(rules=rules[1:]), SETUP).slots_read()
