"""The paper pipeline reproduces seed 000's callback frame by frame on the rendered samples."""

from __future__ import annotations

from pathlib import Path

import cv2

from conftest import CLIP, IMAGES, PIPELINES, read_jsonl
from seed000_transcription import seed_callback


def _assert_same(record: dict, seed: tuple[int, int, float] | None, where: str) -> None:
    if seed is None:
        assert record["detections"] == [], where
        return
    (detection,) = record["detections"]
    b, a, radius = seed
    x, y = detection["center"]
    # aerovis keeps the centroid's fraction, rounded to 0.01; the seed truncates it, so the
    # true centroid lies in [b, b + 1) and its rounding in [b, b + 1].
    assert b <= x <= b + 1 and a <= y <= a + 1, (where, detection, seed)
    assert abs(detection["radius_px"] - radius) < 1e-3 + 5e-4, (where, detection, seed)
    assert detection["label"] == "obstacle"


def test_paper_pipeline_equals_the_seed_on_every_video_frame(cli, tmp_path: Path) -> None:
    out = tmp_path / "paper.jsonl"
    result = cli("detect", CLIP, "--pipeline", PIPELINES / "red-obstacle-paper.yaml",
                 "--out", out, "-q")
    assert result.code == 0, result.stderr
    records = read_jsonl(out)
    capture = cv2.VideoCapture(str(CLIP))
    seen = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        _assert_same(records[seen], seed_callback(image), f"frame {seen}")
        seen += 1
    assert seen == len(records) > 100
    assert sum(bool(r["detections"]) for r in records) > 80


def test_paper_pipeline_equals_the_seed_on_the_images(cli) -> None:
    result = cli("detect", IMAGES, "--pipeline", "red-obstacle-paper", "-q")
    assert result.code == 0, result.stderr
    records = result.records
    assert len(records) == len(list(IMAGES.glob("*.png"))) >= 3
    for record in records:
        _assert_same(record, seed_callback(cv2.imread(record["source"])), record["source"])
