"""Seed 001's entry points: the paper pipeline against a transcription of the report, and the
entry-points pipeline against the facades' ground truth."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import jsonschema
import pytest

from aerovis.schemas import load_schema

from conftest import REPO, SAMPLES, read_jsonl
from seed001_transcription import seed_get_contours

FACADES = read_jsonl(SAMPLES / "facades" / "truth.jsonl")
CALIBRATION = REPO / "calibrations" / "sample-1280x720.yaml"
sys.path.insert(0, str(REPO / "benchmarks"))
import entry_points  # noqa: E402  (the benchmark's scoring is the one tested here)


def test_paper_pipeline_equals_the_reports_get_contours(cli) -> None:
    for row in FACADES:
        path = SAMPLES / row["file"]
        result = cli("detect", path, "--pipeline", "entry-points-paper", "-q")
        assert result.code == 0, result.stderr
        (record,) = result.records
        ours = [(d["label"], d["center"], d["area_px"]) for d in record["detections"]]
        seed = seed_get_contours(cv2.imread(str(path)))
        assert len(ours) == len(seed), row["file"]
        for (label, center, area), (s_label, s_center, s_area) in zip(ours, seed, strict=True):
            assert label == s_label, row["file"]
            # the seed truncates w/2 and h/2; aerovis keeps the half pixel
            assert [int(center[0] - 0.25), int(center[1] - 0.25)] == list(s_center) or \
                all(abs(a - b) <= 0.5 for a, b in zip(center, s_center, strict=True))
            assert abs(area - s_area) <= 0.05, row["file"]


def test_entry_points_pipeline_meets_its_accuracy_goals() -> None:
    """Issue 8's goals on the shipped facades (1-4 panes, field conditions). One over-burnt
    brick at the bottom of a brick wall is taken for a hole."""
    score = entry_points.evaluate("entry-points", FACADES)
    assert score["recall_pct"] >= 97, score
    assert score["classification_pct"] >= 97, score
    assert score["false_on_bare_walls"] == 0, score
    assert score["false_detections"] <= 1, score
    assert score["area_error_facing_pct"] <= 3.0, score
    assert score["area_error_turned_pct"] <= 6.0, score
    assert score["box_iou_median"] >= 0.95, score


def test_panes_of_one_window_are_one_detection() -> None:
    """Every window with 2-4 panes is found once, as one window, not as its panes."""
    multi = [r for r in FACADES if any((o["panes"] or 1) > 1 for o in r["objects"])]
    score = entry_points.evaluate("entry-points", multi)
    assert score["classification_pct"] == 100.0, score
    assert score["false_detections"] <= 1, score


def test_paper_pipeline_fails_where_the_issue_says() -> None:
    score = entry_points.evaluate("entry-points-paper", FACADES)
    assert score["recall_pct"] < 60, score  # brick walls become one contour


def test_bare_walls_give_no_detection(cli) -> None:
    for name in ("plain-bare-3m.jpg", "brick-bare-3m.jpg"):
        result = cli("detect", SAMPLES / "facades" / name, "-p", "entry-points", "-q")
        assert result.records[0]["detections"] == [], name


def test_metric_output_with_calibration_and_distance(cli) -> None:
    row = next(r for r in FACADES if r["file"] == "facades/plain-3m.jpg")
    result = cli("detect", SAMPLES / row["file"], "-p", "entry-points", "--calibration",
                 CALIBRATION, "--distance", "3", "-q")
    assert result.code == 0, result.stderr
    (record,) = result.records
    jsonschema.Draft202012Validator(load_schema()).validate(record)
    windows = [d for d in record["detections"] if d["label"] == "window"]
    truth = sorted(o["area_m2"] for o in row["objects"] if o["label"] == "window")
    assert sorted(round(d["area_m2"], 2) for d in windows) == truth
    for d in windows:
        assert d["vertices"] == 4 and len(d["polygon"]) == 4
        assert d["width_m"] > 0.3 and d["height_m"] > 0.4


def test_a_far_small_hole_survives_a_metric_threshold(cli, tmp_path: Path) -> None:
    """0.2 m2 at 6 m is about 4500 px: a 7000 px threshold drops it, 0.1 m2 does not."""
    text = (REPO / "pipelines" / "entry-points.yaml").read_text()
    metric = tmp_path / "metric.yaml"
    contours = "contours: {retrieval: external, min_area_px: 800}"
    assert contours in text
    metric.write_text(text.replace(contours, "contours: {min_area_px: 7000}"))
    row = next(r for r in FACADES if r["file"] == "facades/plain-6m.jpg")
    hole_area = min(o["area_m2"] for o in row["objects"] if o["label"] == "hole")
    assert hole_area == 0.2
    fixed = cli("detect", SAMPLES / row["file"], "-p", metric, "-q").records[0]
    metric.write_text(text.replace(contours, "contours: {min_area_m2: 0.1}"))
    scaled = cli("detect", SAMPLES / row["file"], "-p", metric, "-c", CALIBRATION,
                 "--distance", "6", "-q").records[0]
    holes = [d for d in scaled["detections"] if d["label"] == "hole"]
    assert len(holes) == 1 and abs(holes[0]["area_m2"] - 0.2) < 0.02
    assert not [d for d in fixed["detections"] if d["label"] == "hole"]
    json.dumps(scaled)


def test_a_held_out_set_renders_from_its_own_seed_and_scores(tmp_path: Path) -> None:
    """benchmarks/field_accuracy.py and entry_points.py score sets rendered elsewhere: their
    names carry the seed, so they never pass for the shipped pictures, and `root` finds them."""
    rows = entry_points.render_held_out(tmp_path, seed=5, count=3)
    render = sys.modules["render_facades"]
    *facades, calibration = rows
    assert calibration["file"] == "facades/calibration-type1-1m.jpg"
    shipped = {row["file"] for row in FACADES}
    for row in facades:
        assert row["file"].startswith("facades/s5-") and row["file"] not in shipped
        assert row["condition"] in render.CONDITIONS and abs(row["yaw_deg"]) <= 10
        assert 2.0 <= row["distance_m"] <= 6.0
        for obj in row["objects"]:
            assert obj["label"] in ("window", "hole")
            assert obj["label"] == "hole" or 1 <= obj["panes"] <= 4
    score = entry_points.evaluate("entry-points", rows, root=tmp_path)
    openings = sum(len(row["objects"]) for row in facades)
    assert score["found"].endswith(f"/{openings}")
    assert score["false_on_bare_walls"] == 0


def test_the_walls_yaw_is_estimated_on_every_shipped_facade(cli) -> None:
    """metric_area's yaw, from the windows' sides and the brick courses, on every shipped
    picture with openings (turned up to 10 degrees either way, facing, in field conditions)."""
    for row in FACADES:
        if not row["objects"] or row["file"].endswith("calibration-type1-1m.jpg"):
            continue
        result = cli("detect", SAMPLES / row["file"], "-p", "entry-points", "-c", CALIBRATION,
                     "--distance", str(row["distance_m"]), "-q")
        assert result.code == 0, result.stderr
        yaws = {d["wall_yaw_deg"] for d in result.records[0]["detections"]}
        assert len(yaws) == 1, row["file"]
        assert yaws.pop() == pytest.approx(row["yaw_deg"], abs=1.5), row["file"]


def test_every_window_on_the_shipped_brick_walls_is_found_whole() -> None:
    """Brick walls, field conditions included (a blue cast, dark, heavy JPEG): glass whose
    upper panes reflect as much light as the brick is found by its colour, so each window is
    one detection the size of its frame (the blue-cast wall's three-pane window was missed
    before `wall_colour_mask`)."""
    brick = [r for r in FACADES if r["wall"] == "brick" or r["file"].endswith("1m.jpg")]
    score = entry_points.evaluate("entry-points", brick)
    assert score["recall_pct"] == 100.0, score
    assert score["classification_pct"] == 100.0, score
    assert score["area_error_windows_pct"] <= 2.0, score
    assert score["false_on_bare_walls"] == 0, score


def test_frames_on_heavy_jpeg_walls_are_found_whole(tmp_path: Path) -> None:
    """Facing walls of tuning seed 4 saved at JPEG quality 22 to 35: the frame's colour
    drifts towards its edge and the edge is smeared over several pixels, so the frame's
    edge is the steepest change near where the profile leaves the frame's colour, and the
    glass's blur is kept out of the frame's run. Before, a window there measured 17 % short
    (its wood frame missed on brick) and windows were 7.5 % off on average."""
    rows = entry_points.render_held_out(
        tmp_path, seed=4, count=40,
        keep=lambda facade: facade.condition == "jpeg" and facade.yaw_deg == 0)
    assert len(rows) == 4  # three facades and the calibration picture
    score = entry_points.evaluate("entry-points", rows, root=tmp_path)
    assert score["recall_pct"] == 100.0, score
    assert score["area_error_windows_pct"] <= 2.0, score
    assert score["area_error_facing_pct"] <= 3.0, score
