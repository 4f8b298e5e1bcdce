"""`aerovis detect` end to end: output format, inputs, frame selection and bad inputs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import jsonschema
import numpy as np
import pytest

from aerovis.schemas import load_schema

from conftest import CLIP, IMAGES, read_jsonl

VALIDATOR = jsonschema.Draft202012Validator(load_schema())


def _write_images(folder: Path, names: list[str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(names):
        image = np.full((48, 64, 3), 40 + i, np.uint8)
        cv2.rectangle(image, (10, 10), (40, 40), (0, 0, 230), -1)
        assert cv2.imwrite(str(folder / name), image)


def test_every_frame_gives_one_schema_valid_record(cli) -> None:
    result = cli("detect", CLIP)
    assert result.code == 0
    records = result.frames
    assert len(records) == int(cv2.VideoCapture(str(CLIP)).get(cv2.CAP_PROP_FRAME_COUNT))
    for record in records:
        VALIDATOR.validate(record)
    assert [r["frame"] for r in records] == list(range(len(records)))
    assert {r["source"] for r in records} == {str(CLIP)}
    assert any(r["detections"] == [] for r in records)
    assert all(set(d) == {"label", "bbox", "center", "area_px", "radius_px", "track_id",
                          "age_frames", "velocity_px_s", "ttc_s", "offset", "angle_deg",
                          "size_deg"}
               for r in records for d in r["detections"])
    # stderr carries the summary only: no progress bar when it is not a terminal
    assert result.stderr.startswith(f"aerovis: {len(records)} frames, ")
    assert result.stderr.count("\n") == 1


def test_output_is_deterministic(cli) -> None:
    assert cli("detect", CLIP, "-q").stdout == cli("detect", CLIP, "-q").stdout


def test_out_file_leaves_stdout_empty_and_quiet_leaves_stderr_empty(cli, tmp_path: Path) -> None:
    out = tmp_path / "det.jsonl"
    result = cli("detect", CLIP, "--pipeline", "red-obstacle", "--out", out, "-q")
    assert (result.code, result.stdout, result.stderr) == (0, "", "")
    assert read_jsonl(out) == cli("detect", CLIP, "-q").records


def test_frame_selection_keeps_source_indices(cli) -> None:
    records = cli("detect", CLIP, "--start", "10", "--stride", "7", "--max-frames", "5",
                  "-q").frames
    assert [r["frame"] for r in records] == [10, 17, 24, 31, 38]
    full = cli("detect", CLIP, "-q", "--max-frames", "39").frames

    def found(record: dict) -> list:  # tracks differ: a stride makes other tracks
        return [(d["bbox"], d["center"], d["area_px"]) for d in record["detections"]]

    assert [found(full[i]) for i in (10, 17, 24, 31, 38)] == [found(r) for r in records]
    tail = cli("detect", CLIP, "--start", "100000", "-q")
    assert (tail.code, tail.stdout) == (0, "")


def test_several_inputs_in_order(cli, tmp_path: Path) -> None:
    _write_images(tmp_path / "shots", ["b.png", "a.jpg"])
    pattern = str(tmp_path / "shots" / "*.png")
    records = cli("detect", IMAGES, CLIP, pattern, "--max-frames", "2", "-q").records
    sources = [r["source"] for r in records]
    assert sources[:2] == [str(p) for p in sorted(IMAGES.glob("*.png"))[:2]]
    assert sources[2:4] == [str(CLIP)] * 2
    assert sources[4:] == [str(tmp_path / "shots" / "b.png")]
    assert [r["t"] for r in records[:2]] == [None, None]


def test_folder_order_is_natural_and_non_images_are_skipped(cli, tmp_path: Path) -> None:
    folder = tmp_path / "frames"
    _write_images(folder, ["f10.png", "f2.png", "f1.png"])
    (folder / "notes.txt").write_text("not an image")
    result = cli("detect", folder)
    assert result.code == 0
    assert [Path(r["source"]).name for r in result.records] == ["f1.png", "f2.png", "f10.png"]
    assert [r["frame"] for r in result.records] == [0, 1, 2]
    assert all(len(r["detections"]) == 1 for r in result.records)
    assert "warning: " in result.stderr and "notes.txt" in result.stderr


def test_a_single_image_and_a_glob(cli, tmp_path: Path) -> None:
    _write_images(tmp_path, ["one.png", "two.png"])
    single = cli("detect", tmp_path / "one.png", "-q").records
    assert [(Path(r["source"]).name, r["frame"]) for r in single] == [("one.png", 0)]
    (detection,) = single[0]["detections"]
    assert detection["bbox"] == [10, 10, 31, 31]
    globbed = cli("detect", str(tmp_path / "*.png"), "-q").records
    assert [Path(r["source"]).name for r in globbed] == ["one.png", "two.png"]


def test_truncated_video_keeps_its_records_warns_and_exits_3(cli, tmp_path: Path) -> None:
    data = CLIP.read_bytes()
    cut = tmp_path / "cut.mp4"
    if data.find(b"moov") > data.find(b"mdat"):
        pytest.fail("the sample clip should keep its index first (faststart)")
    cut.write_bytes(data[: len(data) // 2])
    out = tmp_path / "cut.jsonl"
    result = cli("detect", cut, CLIP, "--max-frames", "1000", "--out", out)
    assert result.code == 3
    records = [r for r in read_jsonl(out) if "event" not in r]
    cut_records = [r for r in records if r["source"] == str(cut)]
    total = int(cv2.VideoCapture(str(CLIP)).get(cv2.CAP_PROP_FRAME_COUNT))
    assert 10 < len(cut_records) < total
    assert [r["frame"] for r in cut_records] == list(range(len(cut_records)))
    assert any(r["source"] == str(CLIP) for r in records), "the next input still runs"
    assert "aerovis: error: " in result.stderr and "truncated" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_corrupt_image_in_a_folder_is_reported_and_the_rest_processed(
    cli, tmp_path: Path
) -> None:
    folder = tmp_path / "frames"
    _write_images(folder, ["a.png", "c.png"])
    (folder / "b.png").write_bytes(b"\x89PNG broken")
    result = cli("detect", folder)
    assert result.code == 3
    assert [Path(r["source"]).name for r in result.records] == ["a.png", "c.png"]
    assert "could not be decoded" in result.stderr and "b.png" in result.stderr


def test_profile_prints_each_stage_on_stderr(cli) -> None:
    result = cli("detect", CLIP, "--profile", "--max-frames", "5")
    assert result.code == 0
    assert len(result.records) == 5
    for label in ("0:normalize_light", "1:hsv_hysteresis", "2:morphology", "3:contours",
                  "4:enclosing_circle", "5:uniform_regions", "6:solid_regions", "7:emit"):
        assert label in result.stderr
    assert "frames/s" in result.stderr


def test_verbose_names_the_pipeline(cli) -> None:
    result = cli("detect", CLIP, "-v", "--max-frames", "1")
    assert "pipeline red-obstacle" in result.stderr
    assert "normalize_light -> hsv_hysteresis" in result.stderr


def test_a_pipeline_copied_elsewhere_runs_the_same(cli, tmp_path: Path) -> None:
    copy = tmp_path / "mine.yaml"
    shutil.copy(Path(__file__).parents[1] / "pipelines" / "red-obstacle.yaml", copy)
    mine = cli("detect", CLIP, "--pipeline", copy, "-q", "--max-frames", "30").records
    assert mine == cli("detect", CLIP, "-q", "--max-frames", "30").records


def test_records_serialise_compactly(cli) -> None:
    line = cli("detect", CLIP, "-q", "--max-frames", "1").stdout.splitlines()[0]
    assert json.loads(line)["frame"] == 0 and line.startswith('{"source": ')


def test_a_truncated_jpeg_is_refused_quietly_and_the_rest_processed(cli, tmp_path) -> None:
    folder = tmp_path / "shots"
    _write_images(folder, ["a.jpg", "c.jpg"])
    whole = (folder / "a.jpg").read_bytes()
    (folder / "b.jpg").write_bytes(whole[: len(whole) // 2])
    (folder / "._a.jpg").write_bytes(b"resource fork")  # hidden: skipped, not an error
    result = cli("detect", folder)
    assert result.code == 3
    assert [Path(r["source"]).name for r in result.records] == ["a.jpg", "c.jpg"]
    assert "b.jpg" in result.stderr and "Premature end" not in result.stderr


def test_a_glob_skips_files_that_are_neither_images_nor_videos(cli, tmp_path) -> None:
    _write_images(tmp_path, ["one.png"])
    (tmp_path / "notes.txt").write_text("flight notes")
    result = cli("detect", str(tmp_path / "*"))
    assert result.code == 0
    assert [Path(r["source"]).name for r in result.records] == ["one.png"]
    assert "notes.txt" in result.stderr and "warning: " in result.stderr
