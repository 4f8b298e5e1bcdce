"""`wall_colour_mask` on drawn brick and plaster walls with known geometry: glass as bright as
the brick is found by its colour at any exposure and through haze, bare brick gives nothing, a
grey wall is left alone; and the two window-stage rules that a mask of whole windows needs
(`frame_edges` leaves a region that holds its frame alone, `merge_panes` does not join two
windows across a course of bricks)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from aerovis.frame import Frame
from aerovis.stages.base import FrameContext, StageSetup
from aerovis.stages.chroma import WallColourMask, WallColourMaskParams
from aerovis.stages.classify import rectangularity
from aerovis.stages.contours import Contours, ContoursParams
from aerovis.stages.frames import FrameEdges, FrameEdgesParams
from aerovis.stages.intensity import IntensityMask, IntensityMaskParams
from aerovis.stages.panes import MergePanes, MergePanesParams

SETUP = StageSetup(base_dir=Path("."))
BRICK = (62, 80, 152)
MORTAR = (158, 166, 172)
PLASTER = (186, 188, 186)
AIRLIGHT = (205, 200, 192)
COURSE_PX, JOINT_PX, BRICK_PX = 24, 4, 80


def brick_wall(rng: np.random.Generator, shade: float = 0.2,
               size: tuple[int, int] = (480, 640)) -> np.ndarray:
    """Running-bond bricks of random shade (1 +- `shade`), a few over-burnt to 0.6, with
    mortar joints and sensor noise (float BGR)."""
    height, width = size
    image = np.empty((height, width, 3), np.float32)
    image[:] = MORTAR
    for top in range(0, height, COURSE_PX):
        offset = 0 if (top // COURSE_PX) % 2 == 0 else BRICK_PX // 2
        for left in range(offset - BRICK_PX, width, BRICK_PX):
            factor = rng.uniform(1 - shade, 1 + shade) * (0.6 if rng.uniform() < 0.05 else 1)
            tint = rng.normal(0, 1, 3) * (3, 4, 7)
            x0, x1 = max(left, 0), max(left + BRICK_PX - JOINT_PX, 0)
            image[top:top + COURSE_PX - JOINT_PX, x0:x1] = np.float32(BRICK) * factor + tint
    return image + rng.normal(0, 1.5, image.shape).astype(np.float32)


def bright_window(image: np.ndarray, box: tuple[int, int, int, int],
                  frame: tuple[int, int, int] = (178, 182, 184), frame_px: int = 14) -> None:
    """A framed window whose glass reflects sky: dark at the bottom, at the top as bright in
    gray as the brick (a blue-grey with little colour)."""
    x, y, w, h = box
    image[y:y + h, x:x + w] = frame
    gy0, gy1 = y + frame_px, y + h - frame_px
    top = np.linspace(1.0, 0.0, gy1 - gy0, dtype=np.float32)[:, None, None]
    glass = np.float32((44, 39, 35)) + np.float32((150, 130, 112)) * 0.45 * top
    image[gy0:gy1, x + frame_px:x + w - frame_px] = glass


def to_picture(image: np.ndarray) -> np.ndarray:
    return np.clip(image + 0.5, 0, 255).astype(np.uint8)


def colour_mask(picture: np.ndarray, **params: object) -> np.ndarray:
    ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture)
    WallColourMask(WallColourMaskParams(combine="replace", **params), SETUP).process(ctx)
    return ctx.mask


def dark_mask(picture: np.ndarray) -> np.ndarray:
    """The dark mask `entry-points` uses (gray, a factor of the 25th percentile)."""
    gray = cv2.cvtColor(picture, cv2.COLOR_BGR2GRAY)
    ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture, gray=gray)
    IntensityMask(IntensityMaskParams(dark={"factor": 0.6, "weak_factor": 0.85}),
                  SETUP).process(ctx)
    return ctx.mask


# Its sides fall off the joints (a joint along a frame is neutral too, and joins the window:
# that is left to the rendered facades).
BOX = (204, 100, 200, 240)


def _glass_share(mask: np.ndarray, box: tuple[int, int, int, int] = BOX,
                 frame_px: int = 14) -> float:
    x, y, w, h = box
    glass = mask[y + frame_px:y + h - frame_px, x + frame_px:x + w - frame_px]
    return float((glass > 0).mean())


def _outside_share(mask: np.ndarray, box: tuple[int, int, int, int] = BOX) -> float:
    x, y, w, h = box
    outside = mask.copy()
    outside[y - 2:y + h + 2, x - 2:x + w + 2] = 0
    return float((outside > 0).mean())


def test_glass_as_bright_as_brick_is_found_by_its_colour() -> None:
    image = brick_wall(np.random.default_rng(1))
    bright_window(image, BOX)
    picture = to_picture(image)
    gray = cv2.cvtColor(picture, cv2.COLOR_BGR2GRAY).astype(np.float32)
    bricks = float(np.median(gray[:80]))
    assert abs(float(np.median(gray[116:144, 218:390])) - bricks) < 0.2 * bricks
    assert _glass_share(dark_mask(picture)) < 0.75  # gray finds only the lower panes
    mask = colour_mask(picture)
    assert _glass_share(mask) > 0.99
    # The grey frame too, so its outline is the window's.
    (outline,) = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[0]
    assert np.allclose(cv2.boundingRect(outline), BOX, atol=2)
    assert _outside_share(mask) == 0.0  # no brick, no mortar joint


@pytest.mark.parametrize("light", ["dim", "bright", "haze"])
def test_the_colour_test_holds_in_any_light(light: str) -> None:
    """A fifth of the exposure, 1.4x with clipping, or haze blending every pixel 45 % of the
    way to a pale airlight: the same glass, and nothing on the brick."""
    image = brick_wall(np.random.default_rng(2))
    bright_window(image, BOX)
    if light == "dim":
        image = image / 5 + np.random.default_rng(3).normal(0, 1.5, image.shape)
    elif light == "bright":
        image = image * 1.4
    else:
        image = image * 0.55 + np.float32(AIRLIGHT) * 0.45
    mask = colour_mask(to_picture(image))
    assert _glass_share(mask) > 0.97
    assert _outside_share(mask) < 0.002


def test_a_bare_brick_wall_gives_nothing() -> None:
    """Bricks of every shade, over-burnt ones and joints along the picture's edges: none
    lacks the wall's colour once the joints are opened away."""
    for seed in range(3):
        picture = to_picture(brick_wall(np.random.default_rng(10 + seed), shade=0.25))
        assert not colour_mask(picture).any()


def test_a_grey_wall_is_left_alone() -> None:
    """Grey plaster has no colour to tell glass from: the mask of the stages before stays."""
    rng = np.random.default_rng(4)
    image = np.empty((480, 640, 3), np.float32)
    image[:] = PLASTER
    image += rng.normal(0, 1.5, image.shape).astype(np.float32)
    bright_window(image, BOX, frame=(226, 229, 231))
    picture = to_picture(image)
    before = dark_mask(picture)
    ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture, mask=before.copy())
    WallColourMask(WallColourMaskParams(), SETUP).process(ctx)
    assert np.array_equal(ctx.mask, before)


@pytest.mark.parametrize("picture", [np.zeros((48, 64, 3), np.uint8),
                                     np.full((48, 64), 120, np.uint8)])
@pytest.mark.parametrize("min_wall_chroma", [0.03, 0.0])
def test_a_black_or_grayscale_frame_changes_nothing(picture: np.ndarray,
                                                    min_wall_chroma: float) -> None:
    before = np.zeros(picture.shape[:2], np.uint8)
    before[4:8, 4:8] = 255
    ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture, mask=before.copy())
    WallColourMask(WallColourMaskParams(min_wall_chroma=min_wall_chroma), SETUP).process(ctx)
    assert np.array_equal(ctx.mask, before)


def test_a_neutral_wall_with_no_chroma_floor_is_no_direction() -> None:
    # min_wall_chroma 0 on an exactly grey wall: a projection on a zero vector (NaN weights,
    # found by the fuzz test) would have made the mask of nothing in particular.
    picture = np.full((48, 64, 3), 128, np.uint8)
    picture[10:20, 10:20] = (40, 40, 200)
    before = np.zeros(picture.shape[:2], np.uint8)
    ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture, mask=before.copy())
    with np.errstate(all="raise"):
        WallColourMask(WallColourMaskParams(min_wall_chroma=0.0), SETUP).process(ctx)
    assert np.array_equal(ctx.mask, before)


def test_or_adds_to_the_mask_before() -> None:
    image = brick_wall(np.random.default_rng(5))
    bright_window(image, BOX)
    picture = to_picture(image)
    before = np.zeros(picture.shape[:2], np.uint8)
    before[10:30, 10:30] = 255  # something an earlier stage found elsewhere
    ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture, mask=before)
    WallColourMask(WallColourMaskParams(), SETUP).process(ctx)
    assert ctx.mask[10:30, 10:30].all()
    assert np.array_equal(ctx.mask[60:], colour_mask(picture)[60:])


def test_a_region_that_holds_its_grey_frame_on_brick_keeps_its_size() -> None:
    """The colour mask took frame and glass together: beside the frame are single bricks,
    flat along a side, which must not pass for a second frame."""
    image = brick_wall(np.random.default_rng(6))
    bright_window(image, BOX)
    picture = to_picture(image)
    ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture,
                       mask=colour_mask(picture))
    Contours(ContoursParams(min_area_px=200), SETUP).process(ctx)
    FrameEdges(FrameEdgesParams(), SETUP).process(ctx)
    (region,) = ctx.contours
    assert np.allclose(region.bbox, BOX, atol=1), region.bbox
    assert region.area_px == pytest.approx(BOX[2] * BOX[3], rel=0.02)


def test_two_windows_one_course_apart_stay_two() -> None:
    """Two windows taken whole, one above the other with a single course of evenly shaded
    bricks between them (flat across and, but for its head joints, along, and darker than the
    wall around the pair): not a transom."""
    image = brick_wall(np.random.default_rng(7), shade=0.02)
    upper, lower = (204, 52, 200, 164), (204, 236, 200, 164)  # the gap: rows 216 to 236
    course = image[216:236]
    bricks = course[..., 2] > course[..., 0] + 40
    course[bricks] *= 0.9  # a little darker than the wall around: it could be a bar's colour
    bright_window(image, upper)
    bright_window(image, lower)
    picture = to_picture(image)
    ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture,
                       mask=colour_mask(picture))
    Contours(ContoursParams(min_area_px=200), SETUP).process(ctx)
    assert len(ctx.contours) == 2
    MergePanes(MergePanesParams(), SETUP).process(ctx)
    assert sorted(b.bbox[1] for b in ctx.contours) == pytest.approx([52, 236], abs=2)


def test_glass_with_half_its_frame_is_filled_to_a_rectangle() -> None:
    """A brown frame shaded darker towards the bottom: the dark mask took the glass and the
    frame's lower half, a notched region that would pass for a hole. Filled to its hull's
    rectangle it is a window as wide as its frame; the three other sides show the frame
    inside, so the region holds its frame, and its top takes the frame of the same width
    and colour found beyond it: the whole window."""
    image = brick_wall(np.random.default_rng(8))
    x, y, w, h = BOX
    frame_px = 14
    image[y:y + h, x:x + w] = (40, 56, 84)
    image[y + frame_px:y + h - frame_px, x + frame_px:x + w - frame_px] = (44, 39, 35)
    picture = to_picture(image)
    mask = np.zeros(picture.shape[:2], np.uint8)
    mask[y + frame_px:y + h - frame_px, x + frame_px:x + w - frame_px] = 255
    mask[y + h // 2:y + h, x:x + w] = 255  # and the lower half of the frame
    regions = {}
    for fill in (0.85, None):
        ctx = FrameContext(frame=Frame("t", 0, None, picture), image=picture, mask=mask)
        Contours(ContoursParams(min_area_px=200), SETUP).process(ctx)
        FrameEdges(FrameEdgesParams(min_hull_fill=fill, max_texture_ratio=1.0),
                   SETUP).process(ctx)
        (regions[fill],) = ctx.contours
    filled = regions[0.85]
    assert rectangularity(filled) > 0.97
    assert np.allclose(filled.bbox, (x, y, w, h), atol=1), filled.bbox
    assert rectangularity(regions[None]) < 0.95  # left notched


BAD_PARAMS = [
    ("wall_colour_mask: {max_wall_share: 1.5}", "max_wall_share"),
    ("wall_colour_mask: {open_px: 0}", "open_px"),
    ("wall_colour_mask: {combine: and}", "combine"),
    ("wall_colour_mask: {min_wall_chroma: -0.1}", "min_wall_chroma"),
    ("wall_colour_mask: {min_area_px: -5}", "min_area_px"),
    ("frame_edges: {max_texture_ratio: 0}", "max_texture_ratio"),
    ("frame_edges: {min_hull_fill: 1.5}", "min_hull_fill"),
    ("wall_colour_mask: {share: 0.5}", "unknown key 'share'"),
    ("frame_edges: {min_inner_frame_sides: 1}", "min_inner_frame_sides"),
]


@pytest.mark.parametrize(("stage", "message"), BAD_PARAMS)
def test_bad_wall_colour_parameters_exit_2_with_one_line(cli, tmp_path: Path, stage: str,
                                                         message: str) -> None:
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(f"version: 1\nstages:\n  - gray\n  - intensity_mask\n  - {stage}\n"
                        "  - emit\n")
    result = cli("validate", pipeline)
    assert result.code == 2, result.stderr
    assert message in result.stderr and result.stderr.count("\n") == 1
    assert "Traceback" not in result.stderr


def test_adding_to_a_mask_no_stage_wrote_exits_2(cli, tmp_path: Path) -> None:
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text("version: 1\nstages:\n  - wall_colour_mask\n  - emit\n")
    result = cli("validate", pipeline)
    assert result.code == 2, result.stderr
    assert "mask" in result.stderr and result.stderr.count("\n") == 1
    assert "Traceback" not in result.stderr
    pipeline.write_text("version: 1\nstages:\n  - wall_colour_mask: {combine: replace}\n"
                        "  - contours\n  - emit\n")
    assert cli("validate", pipeline).code == 0
