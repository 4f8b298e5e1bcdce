"""The shipped samples are what samples/render.py renders from its fixed seeds.

Re-rendering on another CPU gives slightly different pixels and encoded bytes (SIMD paths and
encoders differ), so fresh and shipped media are compared within tolerances, and what aerovis
detects on them within a pixel (tests/media_compare.py), never bit for bit.
"""

from __future__ import annotations

from pathlib import Path

from conftest import CLIP, CLIP_TRUTH, IMAGES_TRUTH, SAMPLES, load_sample_script, read_jsonl
from media_compare import assert_detections_close, assert_images_close, assert_values_close


def _detect(cli, *args: str | Path) -> list[dict]:
    result = cli("detect", *args, "-q")
    assert result.code == 0, result.stderr
    return [{**r, "source": Path(r["source"]).name} for r in result.frames]


def test_rendering_the_stills_gives_the_shipped_files(cli, tmp_path: Path) -> None:
    render = load_sample_script("render")
    rows = render.render_images(tmp_path)
    assert_values_close(rows, read_jsonl(IMAGES_TRUTH))
    for row in rows:
        assert_images_close(tmp_path / row["file"], SAMPLES / row["file"])
    assert_detections_close(_detect(cli, tmp_path / "images"), _detect(cli, SAMPLES / "images"))


def test_rendering_the_clip_gives_the_shipped_truth_and_detections(cli, tmp_path: Path) -> None:
    render = load_sample_script("render")
    clip = tmp_path / "clip.mp4"
    rows = render.render_clip(clip)
    assert_values_close(rows, read_jsonl(CLIP_TRUTH))
    # Encoder builds differ in bytes; what matters is that aerovis sees the same clip.
    fresh, shipped = _detect(cli, clip), _detect(cli, CLIP)
    assert_detections_close(fresh, shipped, max_frames_differing=1)
    assert sum(bool(r["detections"]) for r in fresh) >= 119


def test_red_obstacle_samples_stay_small() -> None:
    files = [CLIP, CLIP_TRUTH, IMAGES_TRUTH, *(SAMPLES / "images").iterdir()]
    assert sum(p.stat().st_size for p in files) < 5 * 1024 * 1024
    assert CLIP.stat().st_size < 1024 * 1024


def test_rendering_the_facades_gives_the_shipped_files(cli, tmp_path: Path) -> None:
    render = load_sample_script("render_facades")
    rows = render.render_facades(tmp_path / "facades")
    assert_values_close(rows, read_jsonl(SAMPLES / "facades" / "truth.jsonl"))
    for row in rows:
        assert_images_close(tmp_path / row["file"], SAMPLES / row["file"], mean_levels=1.0)
    for pipeline in ("entry-points", "entry-points-paper"):
        fresh = _detect(cli, tmp_path / "facades", "--pipeline", pipeline)
        shipped = _detect(cli, SAMPLES / "facades", "--pipeline", pipeline)
        # A window frame's edge found right at a threshold may flip on another CPU's pixels:
        # allow two of the pictures to differ, and every other one within 2 px.
        assert_detections_close(fresh, shipped, px=2.0, max_frames_differing=2)
    facades = list((SAMPLES / "facades").iterdir())
    assert sum(p.stat().st_size for p in facades) < 3 * 1024 * 1024
