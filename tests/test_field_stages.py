"""The stages of the robust `red-obstacle` default, on synthetic frames with known light."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from aerovis.frame import Blob, Frame
from aerovis.stages.base import FrameContext, StageSetup
from aerovis.stages.circle import EnclosingCircle, EnclosingCircleParams
from aerovis.stages.contours import blob_from_contour
from aerovis.stages.hysteresis import HsvHysteresis, HsvHysteresisParams, grow_regions
from aerovis.stages.light import NormalizeLight, NormalizeLightParams
from aerovis.stages.shape import SolidRegions, SolidRegionsParams, circle_fill

SETUP = StageSetup(base_dir=Path("."))
RED_BGR = (40, 40, 200)


def _ctx(image: np.ndarray) -> FrameContext:
    return FrameContext(frame=Frame("test", 0, None, image), image=image)


def _scene() -> np.ndarray:
    """Gray wall with gray cards from dark to white, a red and a green card (sRGB)."""
    rng = np.random.default_rng(3)
    img = np.full((180, 320, 3), 128, np.uint8)
    img += rng.integers(0, 6, img.shape, dtype=np.uint8)
    for i, level in enumerate((20, 60, 110, 170, 230)):
        img[10:50, 10 + 60 * i: 60 + 60 * i] = level
    img[80:140, 40:120] = RED_BGR
    img[80:140, 200:280] = (60, 160, 60)
    return img


def _in_linear(img: np.ndarray, gains_bgr: tuple[float, float, float], haze: float = 0.0,
               airlight: float = 0.8) -> np.ndarray:
    """Apply a cast, an exposure (the gains) and haze in linear light, as a camera sees them."""
    linear = (img.astype(np.float64) / 255.0) ** 2.2 * np.array(gains_bgr)
    linear = linear * (1 - haze) + airlight * haze
    return np.clip(255.0 * np.clip(linear, 0, 1) ** (1 / 2.2) + 0.5, 0, 255).astype(np.uint8)


def _normalized(img: np.ndarray, **params: object) -> np.ndarray:
    ctx = _ctx(img)
    NormalizeLight(NormalizeLightParams(**params), SETUP).process(ctx)
    assert ctx.image is not img and ctx.frame.image is img  # the decoded frame is untouched
    return ctx.image


def _hue_sat(bgr: np.ndarray) -> tuple[float, float]:
    h, s, _ = cv2.cvtColor(np.uint8([[bgr]]), cv2.COLOR_BGR2HSV)[0, 0]
    return (float(h) if h < 90 else float(h) - 180.0), float(s)


@pytest.mark.parametrize("gains", [(1.6, 1.05, 0.6), (0.4, 0.8, 1.3)], ids=["blue", "tungsten"])
def test_a_colour_cast_is_undone(gains: tuple[float, float, float]) -> None:
    cast = _in_linear(_scene(), gains)
    wall = cast[160:175, 10:300].reshape(-1, 3).mean(axis=0)
    assert wall.max() - wall.min() > 40  # the cast is strong
    fixed = _normalized(cast)
    wall = fixed[160:175, 10:300].reshape(-1, 3).mean(axis=0)
    assert wall.max() - wall.min() < 16  # gray world over the cards leaves a trace
    hue, sat = _hue_sat(fixed[110, 80])
    assert abs(hue) <= 3 and sat > 170


def test_haze_is_lifted_and_saturation_comes_back() -> None:
    hazy = _in_linear(_scene(), (1.0, 1.0, 1.0), haze=0.6)
    assert _hue_sat(hazy[110, 80])[1] < 100
    hue, sat = _hue_sat(_normalized(hazy)[110, 80])
    assert abs(hue) <= 3 and sat > 160


def test_a_dark_frame_is_brightened_within_the_gain_limit() -> None:
    dark = _in_linear(_scene(), (1 / 6,) * 3)
    fixed = _normalized(dark)
    assert fixed[10:50, 250:300].mean() > 200  # the white card is white again
    capped = _normalized(dark, max_gain=2.0)
    assert capped[10:50, 250:300].mean() < 170
    assert abs(_hue_sat(fixed[110, 80])[0]) <= 3


def test_balance_none_keeps_the_cast() -> None:
    cast = _in_linear(_scene(), (1.6, 1.05, 0.6))
    kept = _normalized(cast, balance="none", black_percentile=0.0)
    wall = kept[160:175, 10:300].reshape(-1, 3).mean(axis=0)
    assert wall[0] - wall[2] > 40


def test_normalize_light_params_are_checked() -> None:
    with pytest.raises(ValidationError):
        NormalizeLightParams(white_percentile=40.0)
    with pytest.raises(ValidationError):
        NormalizeLightParams(max_gain=0.5)
    with pytest.raises(ValidationError):
        NormalizeLightParams(balance="retinex")


def test_hysteresis_grows_from_strong_into_connected_weak_pixels() -> None:
    strong = np.zeros((40, 80), np.uint8)
    weak = np.zeros_like(strong)
    weak[5:25, 5:25] = 255
    strong[10:20, 10:20] = 255  # a strong core in a weak ring: kept whole
    weak[5:25, 40:60] = 255
    strong[6, 41] = 255  # one strong pixel in a weak patch: dropped by the share rule
    weak[30:38, 60:78] = 255  # weak only: dropped
    mask = grow_regions(strong, weak, min_strong_px=1, min_strong_share=0.2)
    assert mask[5:25, 5:25].min() == 255
    assert mask[:, 35:].max() == 0
    loose = grow_regions(strong, weak, min_strong_px=1)
    assert loose[5:25, 40:60].min() == 255 and loose[30:38, 60:78].max() == 0
    assert grow_regions(np.zeros_like(strong), weak, 1).max() == 0


def test_hsv_hysteresis_keeps_a_shaded_red_edge_and_refuses_orange() -> None:
    img = np.full((60, 120, 3), 128, np.uint8)
    cv2.circle(img, (30, 30), 14, (50, 60, 160), -1)  # shaded rim: weak red
    cv2.circle(img, (30, 30), 9, RED_BGR, -1)  # lit core: strong red
    cv2.rectangle(img, (70, 15), (110, 45), (30, 110, 230), -1)  # orange, hue 13
    params = HsvHysteresisParams(strong=[[[175, 150, 60], [3, 255, 255]]],
                                 weak=[[[170, 80, 35], [15, 255, 255]]], min_strong_px=4)
    ctx = _ctx(img)
    HsvHysteresis(params, SETUP).process(ctx)
    assert ctx.mask is not None
    assert ctx.mask[30, 30] == 255 and ctx.mask[30, 17] == 255  # the rim is in
    assert ctx.mask[:, 65:].max() == 0  # orange has no strong pixel


def test_hsv_hysteresis_params_refuse_bad_ranges() -> None:
    with pytest.raises(ValidationError):
        HsvHysteresisParams(strong=[[[0, 300, 0], [5, 255, 255]]],
                            weak=[[[0, 0, 0], [9, 255, 255]]])
    with pytest.raises(ValidationError):
        HsvHysteresisParams(strong=[[[0, 100, 0], [5, 255, 255]]], weak=[])
    with pytest.raises(ValidationError):
        HsvHysteresisParams(strong=[[[0, 100, 0], [5, 255, 255]]],
                            weak=[[[0, 0, 0], [9, 255, 255]]], min_strong_share=1.5)


def _disc_blob(radius: int, size: tuple[int, int]) -> Blob:
    mask = np.zeros(size, np.uint8)
    cv2.circle(mask, (size[1] // 2, size[0] // 2), radius, 255, -1)
    (contour,), _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return blob_from_contour(contour)


def test_the_size_rule_follows_the_frame_width() -> None:
    stage = EnclosingCircle(EnclosingCircleParams(min_radius_of_width=0.005), SETUP)
    for width, radius, kept in ((1280, 5, False), (1280, 8, True), (640, 5, True)):
        ctx = _ctx(np.zeros((width * 9 // 16, width, 3), np.uint8))
        ctx.contours = [_disc_blob(radius, ctx.image.shape[:2])]
        stage.process(ctx)
        assert bool(ctx.contours) is kept, (width, radius)
    with pytest.raises(ValidationError):
        EnclosingCircleParams(min_radius_of_width=0.0)


def test_the_swapped_hue_mask_equals_hsv_ranges_on_the_plain_hue() -> None:
    rng = np.random.default_rng(5)
    hsv = np.stack([rng.integers(0, 180, (64, 96)), rng.integers(0, 256, (64, 96)),
                    rng.integers(0, 256, (64, 96))], axis=-1).astype(np.uint8)
    image = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
    strong = [[[170, 150, 60], [3, 255, 255]]]
    ctx = _ctx(image)
    HsvHysteresis(HsvHysteresisParams(strong=strong, weak=strong), SETUP).process(ctx)
    plain = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    expected = cv2.inRange(plain, (170, 150, 60), (179, 255, 255)) | cv2.inRange(
        plain, (0, 150, 60), (3, 255, 255))
    assert ctx.mask is not None
    # Hue is rounded from the channels; a swap may move a boundary pixel by one unit.
    assert float((ctx.mask != expected).mean()) < 0.01


def test_a_bad_robust_stage_parameter_is_one_line_and_exit_2(cli, tmp_path: Path) -> None:
    pipeline = tmp_path / "bad.yaml"
    pipeline.write_text(
        "version: 1\nstages:\n  - normalize_light: {max_gain: 0.5}\n"
        "  - hsv_hysteresis:\n      strong: [[[170, 170, 110], [3, 255, 255]]]\n"
        "      weak: [[[165, 100, 40], [7, 255, 255]]]\n"
        "  - contours: {}\n  - emit: {}\n")
    result = cli("validate", pipeline)
    assert result.code == 2
    assert "bad.yaml:3: stages[0].normalize_light.max_gain" in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr


def _blob_of(draw: object, size: tuple[int, int] = (120, 160)) -> Blob:
    """The one region a drawing call leaves on an empty mask."""
    mask = np.zeros(size, np.uint8)
    draw(mask)  # type: ignore[operator]
    (contour,), _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return blob_from_contour(contour)


def test_solid_regions_drop_seams_and_fragments_and_keep_plates() -> None:
    square = _blob_of(lambda m: cv2.rectangle(m, (20, 20), (39, 39), 255, -1))
    disc = _blob_of(lambda m: cv2.circle(m, (80, 60), 5, 255, -1))
    plate = _blob_of(lambda m: cv2.rectangle(m, (20, 20), (47, 39), 255, -1))  # 1.4:1
    seam = _blob_of(lambda m: cv2.line(m, (10, 100), (60, 104), 255, 2))
    corner = _blob_of(lambda m: cv2.fillPoly(m, [np.int32([[100, 10], [150, 10], [100, 22]])],
                                             255))  # a thin sliver of a patch
    assert circle_fill(square) > 0.6 and circle_fill(plate) > 0.5 and circle_fill(disc) > 0.7
    assert circle_fill(seam) < 0.1 and circle_fill(corner) < 0.35
    stage = SolidRegions(SolidRegionsParams(keep="all"), SETUP)
    ctx = _ctx(np.zeros((120, 160, 3), np.uint8))
    ctx.contours = [seam, square, corner, disc, plate]
    stage.process(ctx)
    assert ctx.contours == [square, disc, plate]


def test_solid_regions_pick_the_largest_after_dropping_fragments() -> None:
    small = _blob_of(lambda m: cv2.circle(m, (20, 20), 4, 255, -1))
    sliver = _blob_of(lambda m: cv2.line(m, (10, 80), (150, 90), 255, 3))  # larger, thin
    ctx = _ctx(np.zeros((120, 160, 3), np.uint8))
    ctx.contours = [sliver, small]
    assert sliver.area_px > small.area_px
    SolidRegions(SolidRegionsParams(), SETUP).process(ctx)
    assert ctx.contours == [small]
    ctx.contours = [sliver]
    SolidRegions(SolidRegionsParams(), SETUP).process(ctx)
    assert ctx.contours == []
    with pytest.raises(ValidationError):
        SolidRegionsParams(min_circle_fill=1.5)
    with pytest.raises(ValidationError):
        SolidRegionsParams(keep="top_k")


def _bright_room() -> np.ndarray:
    """A wall blown out to white above a brown wood floor, with a red card and a brick."""
    rng = np.random.default_rng(8)
    img = np.full((180, 320, 3), 255, np.uint8)
    img[100:] = (60, 95, 140)  # brown floor (hue 12, not red)
    img[100:] += rng.integers(0, 4, img[100:].shape, dtype=np.uint8)
    img[30:70, 40:100] = (45, 45, 215)  # red card on the wall
    img[120:160, 200:260] = (70, 90, 150)  # brick-brown, the scene's darkest colour
    return img


def test_a_blown_out_wall_votes_for_neutral_light() -> None:
    img = _bright_room()
    fixed = _normalized(img)
    hue, _ = _hue_sat(fixed[50, 70])
    assert abs(hue) <= 3  # the card stays red
    tinted = _normalized(img, clipped_as_white=False)
    # Without the votes the brown floor is taken for gray and the card turns magenta.
    assert _hue_sat(tinted[50, 70])[0] < hue - 3


def test_a_dark_surface_is_not_taken_for_haze() -> None:
    img = _bright_room()
    brick = _hue_sat(img[140, 230])
    fixed = _hue_sat(_normalized(img)[140, 230])
    assert fixed[1] < brick[1] + 40 and fixed[0] >= 5  # not saturated into a red
    dehazed = _hue_sat(_normalized(img, haze_from_share=0.0, haze_full_share=0.01)[140, 230])
    assert dehazed[1] > fixed[1] + 20  # removing its level as if haze saturates it


def test_a_bad_solid_regions_parameter_is_one_line_and_exit_2(cli, tmp_path: Path) -> None:
    pipeline = tmp_path / "bad.yaml"
    pipeline.write_text(
        "version: 1\nstages:\n  - normalize_light: {haze_full_share: 0.0}\n"
        "  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]]]}\n"
        "  - contours: {}\n  - solid_regions: {min_circle_fill: 2}\n  - emit: {}\n")
    result = cli("validate", pipeline)
    assert result.code == 2
    assert "bad.yaml:3: stages[0].normalize_light.haze_full_share" in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    pipeline.write_text(pipeline.read_text().replace("{haze_full_share: 0.0}", "{}"))
    result = cli("validate", pipeline)
    assert result.code == 2
    assert "bad.yaml:6: stages[3].solid_regions.min_circle_fill" in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
