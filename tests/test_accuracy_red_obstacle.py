"""The default pipeline against the samples' ground truth: recall, centroid error, false
positives, frame by frame."""

from __future__ import annotations

import math
from typing import Any

from conftest import CLIP, IMAGES, IMAGES_TRUTH, read_jsonl


def _score(records: list[dict[str, Any]], truth: list[dict[str, Any]]) -> dict[str, float]:
    hits = misses = false_positives = 0
    errors: list[float] = []
    for record, expected in zip(records, truth, strict=True):
        if not expected["present"]:
            false_positives += len(record["detections"])
            continue
        if not record["detections"]:
            misses += 1
            continue
        (detection,) = record["detections"]
        errors.append(math.dist(detection["center"], expected["center"]))
        hits += 1
    return {
        "recall": hits / (hits + misses),
        "mean_error_px": sum(errors) / len(errors),
        "max_error_px": max(errors),
        "false_positives": false_positives,
        "absent_frames": sum(not t["present"] for t in truth),
    }


def test_default_pipeline_finds_the_obstacle_in_the_clip(cli, clip_truth) -> None:
    result = cli("detect", CLIP, "-q")
    assert result.code == 0, result.stderr
    records = result.frames
    assert [r["frame"] for r in records] == [t["frame"] for t in clip_truth]
    score = _score(records, clip_truth)
    assert score["absent_frames"] >= 20
    assert score["recall"] == 1.0, score
    assert score["false_positives"] == 0, score
    assert score["mean_error_px"] < 1.5, score
    assert score["max_error_px"] < 3.0, score


def test_times_follow_the_clip_clock(cli, clip_truth) -> None:
    records = cli("detect", CLIP, "-q", "--max-frames", "40").frames
    for record, expected in zip(records, clip_truth, strict=False):
        assert abs(record["t"] - expected["t"]) < 1e-3


def test_default_pipeline_on_the_still_images(cli) -> None:
    truth = {t["file"]: t for t in read_jsonl(IMAGES_TRUTH)}
    records = cli("detect", IMAGES, "-q").frames
    assert len(records) == len(truth)
    for record in records:
        expected = truth[str(record["source"]).split("samples/", 1)[1]]
        if expected["present"]:
            (detection,) = record["detections"]
            assert math.dist(detection["center"], expected["center"]) < 2.0
            x, y, w, h = detection["bbox"]
            tx, ty, tw, th = expected["bbox"]
            assert abs(x - tx) <= 2 and abs(y - ty) <= 2 and abs(w - tw) <= 3 and abs(h - th) <= 3
        else:
            assert record["detections"] == []
