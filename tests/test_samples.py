"""The shipped samples are what samples/render.py renders from its fixed seeds."""

from __future__ import annotations

import hashlib
from pathlib import Path

from conftest import CLIP, CLIP_TRUTH, IMAGES_TRUTH, SAMPLES, load_sample_script, read_jsonl


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_rendering_the_stills_gives_the_shipped_files(tmp_path: Path) -> None:
    render = load_sample_script("render")
    rows = render.render_images(tmp_path)
    assert rows == read_jsonl(IMAGES_TRUTH)
    for row in rows:
        assert _sha(tmp_path / row["file"]) == _sha(SAMPLES / row["file"]), row["file"]


def test_rendering_the_clip_gives_the_shipped_truth_and_detections(cli, tmp_path: Path) -> None:
    render = load_sample_script("render")
    clip = tmp_path / "clip.mp4"
    rows = render.render_clip(clip)
    assert rows == read_jsonl(CLIP_TRUTH)
    # Encoder builds may differ in bytes; what matters is that aerovis sees the same clip.
    fresh = [{**r, "source": ""} for r in cli("detect", clip, "-q").records]
    shipped = [{**r, "source": ""} for r in cli("detect", CLIP, "-q").records]
    assert fresh == shipped


def test_red_obstacle_samples_stay_small() -> None:
    files = [CLIP, CLIP_TRUTH, IMAGES_TRUTH, *(SAMPLES / "images").iterdir()]
    assert sum(p.stat().st_size for p in files) < 5 * 1024 * 1024
    assert CLIP.stat().st_size < 1024 * 1024


def test_rendering_the_facades_gives_the_shipped_files(tmp_path: Path) -> None:
    render = load_sample_script("render_facades")
    rows = render.render_facades(tmp_path / "facades")
    assert rows == read_jsonl(SAMPLES / "facades" / "truth.jsonl")
    for row in rows:
        assert _sha(tmp_path / row["file"]) == _sha(SAMPLES / row["file"]), row["file"]
    facades = list((SAMPLES / "facades").iterdir())
    assert sum(p.stat().st_size for p in facades) < 3 * 1024 * 1024
