"""What the red-obstacle stages do about haze: a coloured airlight, haze that thickens across
the frame, the transmission estimate, and the region rules that follow it; on synthetic
frames with known haze, and on rendered field clips with ground truth."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from pydantic import ValidationError
from test_field_stages import SETUP, _blob_of, _ctx, _hue_sat, _scene

from aerovis.frame import Blob
from aerovis.stages.hysteresis import (
    HsvHysteresis,
    HsvHysteresisParams,
    strong_share_needed,
)
from aerovis.stages.light import NormalizeLight, NormalizeLightParams, tile_bounds
from aerovis.stages.shape import SolidRegions, SolidRegionsParams, min_area_under_haze
from aerovis.stages.texture import UniformRegions, UniformRegionsParams, surface_detail

from conftest import REPO, load_sample_script

RED_CARD = (110, 80)  # a pixel of _scene()'s red card (row, column)


def _hazed(img: np.ndarray, haze: float | np.ndarray,
           airlight_bgr: tuple[float, float, float]) -> np.ndarray:
    """The picture through haze in linear light: I = J t + A (1 - t), t = 1 - haze; `haze`
    is one share or one per pixel."""
    linear = (img.astype(np.float64) / 255.0) ** 2.2
    share = np.asarray(haze, np.float64)
    share = share[..., None] if share.ndim else share
    linear = linear * (1 - share) + np.array(airlight_bgr) * share
    return np.clip(255.0 * np.clip(linear, 0, 1) ** (1 / 2.2) + 0.5, 0, 255).astype(np.uint8)


def _light(img: np.ndarray, **params: Any) -> tuple[np.ndarray, float | None]:
    ctx = _ctx(img)
    NormalizeLight(NormalizeLightParams(**params), SETUP).process(ctx)
    return ctx.image, ctx.transmission


@pytest.mark.parametrize("airlight", [(0.70, 0.78, 0.86), (0.86, 0.80, 0.72)],
                         ids=["warm", "bluish"])
def test_a_coloured_airlight_is_removed_in_its_own_colour(
        airlight: tuple[float, float, float]) -> None:
    hazy = _hazed(_scene(), 0.6, airlight)
    gray, _ = _light(hazy)
    coloured, _ = _light(hazy, black_colour="darkest")
    hue, sat = _hue_sat(coloured[RED_CARD])
    assert abs(hue) <= 2 and sat > 190  # the card is its own red again (204 before haze)
    # One gray level leaves the airlight's colour on the paint: orange or magenta.
    assert abs(_hue_sat(gray[RED_CARD])[0]) >= 4


def test_a_lawn_under_haze_does_not_tint_the_airlight_green() -> None:
    """Over grass the frame's darkest pixels are the lawn: taken as the airlight's colour,
    its green is removed from everything, the sky turns magenta and a tan card red."""
    rng = np.random.default_rng(5)
    img = np.empty((180, 320, 3), np.uint8)
    img[:60], img[60:] = (215, 200, 185), (60, 115, 75)  # a pale sky over a lawn
    img += rng.integers(0, 8, img.shape, dtype=np.uint8)
    img[15:45, 200:260] = (150, 175, 215)  # a tan card against the sky (hue 10)
    img[100:150, 60:140] = (40, 40, 200)  # a red card on the lawn
    for haze in (0.3, 0.45, 0.6):
        hazy = _hazed(img, haze, (0.8, 0.8, 0.8))
        bounded, _ = _light(hazy, black_colour="darkest")
        as_seen, _ = _light(hazy, black_colour="darkest", max_airlight_green=None)
        assert _hue_sat(bounded[30, 230])[0] >= 8, haze  # tan stays tan
        assert _hue_sat(as_seen[30, 230])[0] <= 4, haze  # ... which the lawn's green undid
        hue, sat = _hue_sat(bounded[125, 100])
        assert abs(hue) <= 2 and sat > 200, haze
        lawn = bounded[120, 200].astype(int)
        assert lawn[1] > lawn[0] + 40 and lawn[1] > lawn[2] + 40, haze  # the lawn is green
    with pytest.raises(ValidationError):
        NormalizeLightParams(max_airlight_green=-0.1)


def test_transmission_is_one_when_clear_and_follows_the_haze() -> None:
    assert _light(_scene())[1] == 1.0
    for haze in (0.4, 0.6):
        _, transmission = _light(_hazed(_scene(), haze, (0.8, 0.8, 0.8)))
        assert transmission is not None and abs(transmission - (1 - haze)) < 0.12


def test_tiles_follow_haze_that_thickens_across_the_frame() -> None:
    scene = np.concatenate([_scene(), _scene()], axis=1)  # two red cards, near and far
    haze = np.repeat(np.linspace(0.35, 0.7, scene.shape[1])[None, :], scene.shape[0], 0)
    hazy = _hazed(scene, haze, (0.8, 0.8, 0.8))
    far = (RED_CARD[0], RED_CARD[1] + 320)
    one, _ = _light(hazy)
    tiled, _ = _light(hazy, tiles=4)
    assert _hue_sat(one[far])[1] < 120  # one black point leaves the far side hazy
    assert _hue_sat(tiled[far])[1] > 160 and abs(_hue_sat(tiled[far])[0]) <= 2
    assert tile_bounds(720, 4) == [(0, 180), (180, 360), (360, 540), (540, 720)]
    with pytest.raises(ValidationError):
        NormalizeLightParams(tiles=0)
    with pytest.raises(ValidationError):
        NormalizeLightParams(black_colour="blue")


def test_under_haze_a_region_needs_more_pixels() -> None:
    assert min_area_under_haze(40.0, None) == 0.0 and min_area_under_haze(40.0, 1.0) == 0.0
    assert math.isclose(min_area_under_haze(40.0, 0.5), 120.0)
    brick = _blob_of(lambda m: cv2.rectangle(m, (20, 20), (29, 27), 255, -1))  # 10 x 8 px
    plate = _blob_of(lambda m: cv2.rectangle(m, (60, 20), (89, 41), 255, -1))  # 30 x 22 px
    stage = SolidRegions(SolidRegionsParams(haze_area_px=40, keep="all"), SETUP)
    assert "transmission" in stage.slots_read()
    assert "transmission" not in SolidRegions(SolidRegionsParams(), SETUP).slots_read()
    for transmission, kept in ((None, [brick, plate]), (1.0, [brick, plate]), (0.45, [plate])):
        ctx = _ctx(np.zeros((120, 160, 3), np.uint8))
        ctx.contours, ctx.transmission = [brick, plate], transmission
        stage.process(ctx)
        assert ctx.contours == kept, transmission


def test_under_haze_a_region_must_be_mostly_strong() -> None:
    params = HsvHysteresisParams(strong=[[[175, 150, 60], [3, 255, 255]]],
                                 weak=[[[170, 80, 35], [15, 255, 255]]], min_strong_px=4,
                                 min_strong_share=0.4, haze_strong_share=0.6, max_grow_px=4)
    assert strong_share_needed(params, None) == 0.4 == strong_share_needed(params, 1.0)
    assert math.isclose(strong_share_needed(params, 0.75), 0.5)
    assert strong_share_needed(params, 0.3) == 0.6
    img = np.full((60, 80, 3), 128, np.uint8)
    img[10:50, 10:60] = (80, 90, 150)  # weak red only (a brick's colour)
    for x in range(10, 60, 4):  # half of it in strong red stripes, as noise leaves a brick
        img[10:50, x:x + 2] = (40, 40, 200)
    stage = HsvHysteresis(params, SETUP)
    assert "transmission" in stage.slots_read()
    for transmission, found in ((1.0, True), (0.4, False)):
        ctx = _ctx(img)
        ctx.transmission = transmission
        stage.process(ctx)
        assert ctx.mask is not None and bool(ctx.mask.max()) is found, transmission
    with pytest.raises(ValidationError):
        HsvHysteresisParams(strong=params.strong, weak=params.weak, haze_strong_share=1.5)


def _brick_and_plate(rng: np.random.Generator) -> tuple[np.ndarray, Blob, Blob]:
    """A picture of a red brick patch (pale mortar joints every 12 px) and a red plate, both
    with sensor-like noise, and their outlines."""
    img = np.full((120, 240, 3), 120, np.uint8)
    img[20:100, 20:100] = (40, 40, 190)  # bricks ...
    img[20:100:12, 20:100] = img[21:100:12, 20:100] = (150, 160, 230)  # ... mortar courses
    for row, y in enumerate(range(20, 100, 12)):
        for x in range(20 + 13 * (row % 2), 100, 26):
            img[y:y + 12, x:x + 2] = (150, 160, 230)  # ... and joints, staggered
    img[20:100, 140:220] = (40, 40, 190)  # the plate
    noisy = img.astype(np.int16) + rng.integers(-6, 7, img.shape)
    img = np.clip(noisy, 0, 255).astype(np.uint8)
    brick = _blob_of(lambda m: cv2.rectangle(m, (20, 20), (99, 99), 255, -1), (120, 240))
    plate = _blob_of(lambda m: cv2.rectangle(m, (140, 20), (219, 99), 255, -1), (120, 240))
    return img, brick, plate


def test_uniform_regions_drop_brick_courses_and_keep_paint() -> None:
    img, brick, plate = _brick_and_plate(np.random.default_rng(5))
    brick_detail = surface_detail(img, brick, 5, 2)
    plate_detail = surface_detail(img, plate, 5, 2)
    assert brick_detail is not None and plate_detail is not None
    assert plate_detail < 0.05 < 0.12 < brick_detail
    tiny = _blob_of(lambda m: cv2.rectangle(m, (140, 20), (143, 23), 255, -1), (120, 240))
    assert surface_detail(img, tiny, 5, 2) is None  # a 4 x 4 core: too small to tell
    hazy_only = UniformRegions(UniformRegionsParams(when="haze"), SETUP)
    always = UniformRegions(UniformRegionsParams(), SETUP)
    assert "transmission" in hazy_only.slots_read()
    assert "transmission" not in always.slots_read()
    for stage, transmission, kept in ((hazy_only, 0.45, [plate, tiny]),
                                      (hazy_only, 1.0, [brick, plate, tiny]),
                                      (hazy_only, None, [brick, plate, tiny]),
                                      (always, 1.0, [plate, tiny])):
        ctx = _ctx(img)
        ctx.contours, ctx.transmission = [brick, plate, tiny], transmission
        stage.process(ctx)
        assert ctx.contours == kept, (stage.params.when, transmission)
    for bad in ({"max_detail": 0.0}, {"box_px": 1}, {"core_px": -1}, {"when": "dusk"}):
        with pytest.raises(ValidationError):
            UniformRegionsParams(**bad)


def test_a_haze_rule_without_normalize_light_is_one_line_and_exit_2(cli, tmp_path: Path) -> None:
    pipeline = tmp_path / "hazy.yaml"
    pipeline.write_text(
        "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]]]}\n"
        "  - contours: {}\n  - solid_regions: {haze_area_px: 40}\n  - emit: {}\n")
    result = cli("validate", pipeline)
    assert result.code == 2, result.stderr
    assert "transmission" in result.stderr and "solid_regions" in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr


def _hits_and_false(cli, clip: Path, pipeline: Path | str,
                    truth: list[dict[str, Any]]) -> tuple[float, int]:
    result = cli("detect", clip, "--pipeline", pipeline, "-q")
    assert result.code == 0, result.stderr
    hits = false = 0
    for record, row in zip(result.frames, truth, strict=True):
        if not row["present"]:
            false += bool(record["detections"])
            continue
        x, y, w, h = row["bbox"]
        hits += any(x - 2 <= d["center"][0] <= x + w + 1 and y - 2 <= d["center"][1] <= y + h + 1
                    for d in record["detections"])
    return hits / sum(r["present"] for r in truth), false


#: The default's texture rule, as pipelines/red-obstacle.yaml writes it.
UNIFORM_LINE = "  - uniform_regions: {max_detail: 0.12, when: haze}\n"


def test_under_haze_brick_courses_lit_up_red_are_no_obstacle(cli, tmp_path: Path) -> None:
    """Rendered haze, seed 510 (one of the seeds the rule was tuned on): dehazing turns a
    patch of brick as red as the paint and larger than the obstacle. Without the texture
    rule the brick is a false obstacle in most frames without one and hides the obstacle in
    most with one; with it, neither."""
    render_field = load_sample_script("render_field")
    clip = tmp_path / "haze-510.mp4"
    truth = render_field.render_condition(clip, render_field.CONDITION_BY_NAME["haze"], 510,
                                          54, preset="veryfast")
    default = REPO / "pipelines" / "red-obstacle.yaml"
    without = tmp_path / "without.yaml"
    assert UNIFORM_LINE in default.read_text()
    without.write_text(default.read_text().replace(UNIFORM_LINE, ""))
    recall, false = _hits_and_false(cli, clip, default, truth)
    assert recall >= 0.95 and false == 0, (recall, false)
    recall, false = _hits_and_false(cli, clip, without, truth)
    absent = sum(not r["present"] for r in truth)
    assert recall <= 0.5 and false >= absent / 2, (recall, false)


def test_the_haze_rules_find_obstacles_one_gray_black_point_loses(cli, tmp_path: Path) -> None:
    """Rendered haze (54-frame clips of the benchmark's tuning seeds 13 and 17: a warm and a
    bluish airlight, haze thickening across the frame): the default finds every approach with
    no false obstacle, where the same pipeline without its haze settings (one gray black
    point, no haze rules: the default before them) loses most of them."""
    render_field = load_sample_script("render_field")
    condition = render_field.CONDITION_BY_NAME["haze"]
    default = REPO / "pipelines" / "red-obstacle.yaml"
    before = tmp_path / "before.yaml"
    text = default.read_text()
    settings = ("{black_colour: darkest}", "haze_area_px: 40, ", "      haze_strong_share: 0.5\n",
                UNIFORM_LINE)
    for setting in settings:
        assert setting in text
        text = text.replace(setting, "{}" if setting.startswith("{") else "")
    before.write_text(text)
    for seed in (13, 17):
        clip = tmp_path / f"haze-{seed}.mp4"
        truth = render_field.render_condition(clip, condition, seed, 54, preset="veryfast")
        recall, false = _hits_and_false(cli, clip, default, truth)
        assert recall >= 0.95 and false == 0, (seed, recall, false)
        old_recall, _ = _hits_and_false(cli, clip, before, truth)
        assert old_recall <= 0.5, (seed, old_recall, json.dumps(truth[0]))
