"""The shipped field clips (samples/field): their truth, their re-rendering, and what the
red-obstacle pipelines make of them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import SAMPLES, load_sample_script, read_jsonl
from media_compare import assert_detections_close, assert_values_close

FIELD = SAMPLES / "field"
TRUTH = FIELD / "truth.jsonl"


def _records(cli, clip: Path, pipeline: str) -> list[dict[str, Any]]:
    result = cli("detect", clip, "--pipeline", pipeline, "-q")
    assert result.code == 0, result.stderr
    return result.frames


def _score(records: list[dict[str, Any]], truth: list[dict[str, Any]]) -> tuple[int, int, int]:
    """(hits, frames with the obstacle, false obstacles on frames without)."""
    hits = present = false = 0
    for record, row in zip(records, truth, strict=True):
        if not row["present"]:
            false += bool(record["detections"])
            continue
        present += 1
        x, y, w, h = row["bbox"]
        hits += any(x - 2 <= d["center"][0] <= x + w + 1 and y - 2 <= d["center"][1] <= y + h + 1
                    for d in record["detections"])
    return hits, present, false


def test_every_condition_is_shipped_small_with_truth() -> None:
    render_field = load_sample_script("render_field")
    rows = read_jsonl(TRUTH)
    names = {c.name for c in render_field.CONDITIONS}
    assert {r["condition"] for r in rows} == names
    for name in names:
        frames = [r for r in rows if r["condition"] == name]
        assert any(r["present"] for r in frames) and any(not r["present"] for r in frames)
    assert min(r["radius_px"] for r in rows if r["present"]) < 6.0  # far obstacles are small
    assert sum(p.stat().st_size for p in FIELD.iterdir()) < 3 * 1024 * 1024


def test_rendering_a_condition_gives_the_shipped_truth_and_detections(cli, tmp_path: Path) -> None:
    render_field = load_sample_script("render_field")
    condition = render_field.CONDITION_BY_NAME["haze"]
    clip = tmp_path / "haze.mp4"
    rows = render_field.render_condition(clip, condition, render_field.SHIPPED_SEED,
                                         render_field.SHIPPED_FRAMES)
    assert_values_close(rows, [r for r in read_jsonl(TRUTH) if r["condition"] == "haze"])
    fresh = [{**r, "source": "haze.mp4"} for r in _records(cli, clip, "red-obstacle")]
    shipped = [{**r, "source": "haze.mp4"} for r in _records(cli, FIELD / "haze.mp4",
                                                             "red-obstacle")]
    assert_detections_close(fresh, shipped, max_frames_differing=1)


def test_the_default_holds_where_the_paper_pipeline_fails(cli) -> None:
    truth = read_jsonl(TRUTH)
    totals = {"red-obstacle": [0, 0, 0], "red-obstacle-paper": [0, 0, 0]}
    by_condition: dict[str, dict[str, tuple[int, int, int]]] = {}
    for name in dict.fromkeys(r["condition"] for r in truth):
        rows = [r for r in truth if r["condition"] == name]
        for pipeline, total in totals.items():
            score = _score(_records(cli, FIELD / rows[0]["file"], pipeline), rows)
            by_condition.setdefault(name, {})[pipeline] = score
            # Haze is not solved (README, "Red obstacle in the field"): the shipped haze clip,
            # a warm airlight and haze up to 0.69, defeats both; tests/test_haze_stages.py
            # has rendered haze that the default does find.
            if name != "haze":
                total[:] = [a + b for a, b in zip(total, score, strict=True)]
    default, paper = totals["red-obstacle"], totals["red-obstacle-paper"]
    assert default[0] / default[1] > paper[0] / paper[1] + 0.2, by_condition
    for name in ("far",):
        hits, present, _ = by_condition[name]["red-obstacle"]
        paper_hits = by_condition[name]["red-obstacle-paper"][0]
        assert hits >= math.ceil(0.9 * present) and paper_hits <= present // 3, by_condition


def test_the_default_finds_the_obstacle_in_every_condition_without_false_ones(cli) -> None:
    """Issue 8's goals on the shipped clips (seed 7, never used to choose parameters): recall
    of at least 0.9 in every condition but haze (not solved: see the README), and, over all
    of them haze included, at most one frame without the obstacle that gets one (on this
    machine there are none; one is left for another CPU's rounding of a borderline pixel)."""
    truth = read_jsonl(TRUTH)
    false_total = 0
    for name in dict.fromkeys(r["condition"] for r in truth):
        rows = [r for r in truth if r["condition"] == name]
        hits, present, false = _score(_records(cli, FIELD / rows[0]["file"], "red-obstacle"),
                                      rows)
        if name != "haze":
            assert hits >= math.ceil(0.9 * present), (name, hits, present)
        false_total += false
    assert false_total <= 1


def test_haze_kinds_keep_the_scene_and_change_only_the_haze() -> None:
    render_field = load_sample_script("render_field")
    haze = render_field.CONDITION_BY_NAME["haze"]
    lights, plans = {}, {}
    for kind in render_field.HAZE_KINDS:
        light, frames = render_field.render_frames(haze, 901, 6, kind)
        lights[kind] = light
        plans[kind] = [plan for _, plan in frames]
    assert all(plans[kind] == plans["varied"] for kind in render_field.HAZE_KINDS)
    for kind in ("flat-gray", "gradient"):  # a neutral airlight
        assert np.ptp(lights[kind].airlight_bgr) == 0
    assert np.ptp(lights["varied"].airlight_bgr) > 0
    for kind in ("flat-gray", "colour"):  # one level over the frame
        assert lights[kind].haze_map is None
    for kind in ("varied", "gradient"):  # thicker towards one side
        spread = lights[kind].haze_map.max() - lights[kind].haze_map.min()
        assert 0.05 < spread < 2 * render_field.HAZE_SPREAD * lights[kind].haze
    with pytest.raises(ValueError, match="haze kind"):
        render_field.render_frames(haze, 901, 2, "fog")
