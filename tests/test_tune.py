"""`aerovis tune`: mask ranges from a marked object, parameter search against truth, bad input."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from terminal import run_on_terminal

from aerovis.evaluation.matching import iou
from aerovis.tuning.mask_ranges import propose_mask
from aerovis.tuning.roi import Roi

from conftest import CLIP, IMAGES, REPO, SAMPLES, read_jsonl

TRUTH = SAMPLES / "truth"
PAPER = REPO / "pipelines" / "red-obstacle-paper.yaml"


def _one_error_line(result, code: int, *words: str) -> None:
    assert result.code == code, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aerovis: error: "), result.stderr
    for word in words:
        assert word in lines[0], lines[0]


def _scores(cli, detections: Path, truth: Path, *more: str) -> dict:
    result = cli("eval", detections, truth, "--json", *more)
    assert result.code == 0, result.stderr
    return json.loads(result.stdout)["all"]


def _truth_box(name: str) -> str:
    row = next(r for r in read_jsonl(SAMPLES / "images.truth.jsonl") if r["file"].endswith(name))
    return ",".join(map(str, row["bbox"]))


# ------------------------------------------------------------------ --roi


@pytest.mark.parametrize("name", ["04-rect-near.png", "01-disc-near.png", "02-rect-far.png"])
def test_a_wrong_mask_is_recovered_from_one_still(cli, tmp_path: Path, name: str) -> None:
    """A pipeline looking for blue finds nothing; tuned on one still it finds the red
    obstacle, and the range holds on the clip and the other stills it never saw."""
    blue = tmp_path / "blue.yaml"
    text = PAPER.read_text().replace("[[0, 100, 20], [5, 255, 255]]",
                                     "[[100, 100, 20], [130, 255, 255]]")
    blue.write_text(text.replace("[[175, 100, 20], [179, 255, 255]]",
                                 "[[95, 100, 20], [99, 255, 255]]"))
    still = IMAGES / name
    truth_box = tuple(int(v) for v in _truth_box(name).split(","))
    found = cli("detect", still, "-p", blue, "-q").records[0]["detections"]
    assert all(iou(tuple(d["bbox"]), truth_box) < 0.1 for d in found)  # blue clutter at most
    tuned = tmp_path / "tuned.yaml"
    result = cli("tune", still, "--roi", _truth_box(name), "-p", blue,
                 "--out", tuned)
    assert result.code == 0, result.stderr
    assert "pixel precision" in result.stdout and "IoU" in result.stdout
    (mask,) = [s["hsv_mask"] for s in yaml.safe_load(tuned.read_text())["stages"]
               if isinstance(s, dict) and "hsv_mask" in s]
    ((lower, upper),) = mask["ranges"]
    assert lower[0] > upper[0]  # red wraps through hue 0
    det = tmp_path / "clip.jsonl"
    assert cli("detect", CLIP, "-p", tuned, "-q", "-o", det).code == 0
    clip = _scores(cli, det, TRUTH / "red-obstacle.jsonl")
    assert clip["recall"] >= 0.95 and clip["false_on_empty"] == 0
    det_images = tmp_path / "images.jsonl"
    files = [IMAGES / n for n in ("01-disc-near.png", "02-rect-far.png", "03-clutter-only.png",
                                  "04-rect-near.png")]
    assert cli("detect", *files, "-p", tuned, "-q", "-o", det_images).code == 0
    stills = _scores(cli, det_images, TRUTH / "images.jsonl", "--subset")
    assert stills["recall"] == 1.0 and stills["precision"] == 1.0


def test_the_default_pipeline_takes_the_ranges_into_its_hysteresis(cli, tmp_path: Path) -> None:
    """`tune --roi` on red-obstacle (the default, no -p): the ranges are proposed on the
    image its hsv_hysteresis sees (after normalize_light), the proposal becomes the weak range
    and its core the strong one; a copy of the default seeking blue finds nothing, tuned on
    one still it finds the obstacle in the clip and the stills."""
    default = REPO / "pipelines" / "red-obstacle.yaml"
    blue = tmp_path / "blue.yaml"
    blue.write_text(default.read_text()
                    .replace("strong: [[[170, 160, 90], [3, 255, 255]]]",
                             "strong: [[[100, 160, 90], [125, 255, 255]]]")
                    .replace("weak: [[[165, 100, 40], [7, 255, 255]]]",
                             "weak: [[[95, 100, 40], [130, 255, 255]]]"))
    name = "04-rect-near.png"
    truth_box = tuple(int(v) for v in _truth_box(name).split(","))
    found = cli("detect", IMAGES / name, "-p", blue, "-q").records[0]["detections"]
    assert all(iou(tuple(d["bbox"]), truth_box) < 0.1 for d in found)
    tuned = tmp_path / "tuned.yaml"
    result = cli("tune", IMAGES / name, "--roi", _truth_box(name), "-p", blue, "--out", tuned)
    assert result.code == 0, result.stderr
    assert result.stdout.startswith("hsv_hysteresis strong range: ")
    stages = yaml.safe_load(tuned.read_text())["stages"]
    assert "normalize_light" in stages[0]
    (hysteresis,) = [s["hsv_hysteresis"] for s in stages
                     if isinstance(s, dict) and "hsv_hysteresis" in s]
    ((strong_lo, strong_hi),), ((weak_lo, weak_hi),) = hysteresis["strong"], hysteresis["weak"]
    assert strong_lo[0] == weak_lo[0] > weak_hi[0] == strong_hi[0]  # red, through hue 0
    assert strong_lo[1] > weak_lo[1] and strong_lo[2] > weak_lo[2]  # the core is stricter
    det = tmp_path / "clip.jsonl"
    assert cli("detect", CLIP, "-p", tuned, "-q", "-o", det).code == 0
    clip = _scores(cli, det, TRUTH / "red-obstacle.jsonl")
    assert clip["recall"] >= 0.95 and clip["false_on_empty"] == 0
    det_images = tmp_path / "images.jsonl"
    assert cli("detect", IMAGES, "-p", tuned, "-q", "-o", det_images).code == 0
    stills = _scores(cli, det_images, TRUTH / "images.jsonl")
    assert stills["recall"] == 1.0 and stills["precision"] == 1.0
    # The README's example: no -p, the default pipeline.
    plain = cli("tune", IMAGES / name, "--roi", _truth_box(name), "--out", tmp_path / "my.yaml")
    assert plain.code == 0 and "hsv_hysteresis" in (tmp_path / "my.yaml").read_text()


def _scene(seed: int, gain: float) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """A grey noisy scene with patches of several hues and one yellow-green object."""
    rng = np.random.default_rng(seed)
    hsv = np.zeros((360, 480, 3), np.uint8)
    hsv[..., 1] = rng.integers(0, 40, hsv.shape[:2])
    hsv[..., 2] = rng.integers(60, 200, hsv.shape[:2])
    for hue in (0, 15, 100, 120, 150, 170):  # red, orange, blues, purple, pink clutter
        x, y = int(rng.integers(0, 420)), int(rng.integers(0, 300))
        hsv[y:y + 50, x:x + 50] = (hue, int(rng.integers(120, 255)), int(rng.integers(90, 250)))
    x, y = int(rng.integers(20, 380)), int(rng.integers(20, 260))
    obj = hsv[y:y + 60, x:x + 80]
    obj[..., 0] = rng.integers(36, 44, obj.shape[:2])
    obj[..., 1] = rng.integers(150, 230, obj.shape[:2])
    obj[..., 2] = rng.integers(110, 220, obj.shape[:2])
    bgr = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR).astype(np.float32) * gain
    return np.clip(bgr, 0, 255).astype(np.uint8), (x, y, 80, 60)


def test_mask_proposal_on_another_colour_holds_on_a_new_scene(cli, tmp_path: Path) -> None:
    image, box = _scene(seed=3, gain=1.0)
    proposal = propose_mask(image, Roi(*box))
    (h0, s0, _), (h1, _, _) = proposal.range.lower, proposal.range.upper
    assert h0 <= 38 and h1 >= 42 and h1 - h0 < 30 and s0 >= 32
    assert proposal.precision > 0.95 and proposal.recall > 0.95
    path = tmp_path / "train.png"
    cv2.imwrite(str(path), image)
    tuned = tmp_path / "green.yaml"
    roi = ",".join(map(str, box))
    assert cli("tune", path, "--roi", roi, "-p", PAPER, "--label", "marker",
               "-o", tuned).code == 0
    other, other_box = _scene(seed=11, gain=0.85)  # held out: other layout, dimmer
    held_out = tmp_path / "held-out.png"
    cv2.imwrite(str(held_out), other)
    (record,) = cli("detect", held_out, "-p", tuned, "-q").records
    (found,) = record["detections"]
    assert found["label"] == "marker"
    assert all(abs(a - b) <= 3 for a, b in zip(found["bbox"], other_box, strict=True))


def test_roi_on_a_video_frame(cli, tmp_path: Path) -> None:
    row = next(r for r in read_jsonl(TRUTH / "red-obstacle.jsonl") if r["frame"] == 60)
    (obstacle,) = row["detections"]
    roi = ",".join(map(str, obstacle["bbox"]))
    out = tmp_path / "from-video.yaml"
    result = cli("tune", CLIP, "--frame", "60", "--roi", roi, "-p", PAPER, "-o", out)
    assert result.code == 0, result.stderr
    assert "--frame 60" in out.read_text()
    assert "IoU" in result.stdout
    _one_error_line(cli("tune", CLIP, "--frame", "5000", "--roi", roi), 3, "has no frame 5000")


@pytest.mark.parametrize("roi, words", [
    ("1200,600,200,200", ("reaches outside the 1280x720 image",)),
    ("10,10,0,20", ("has zero size",)),
    ("0,0,1280,720", ("covers the whole image",)),
    ("10,10,20", ("--roi must be X,Y,W,H",)),
    ("-5,10,20,20", ("starts outside the image",)),
])
def test_bad_roi(cli, roi, words) -> None:
    _one_error_line(cli("tune", IMAGES / "02-rect-far.png", "--roi", roi), 2, *words)


def test_roi_bad_input_otherwise(cli, tmp_path: Path) -> None:
    still = IMAGES / "02-rect-far.png"
    _one_error_line(cli("tune", still, "--roi", "1,1,5,5", "-p", "entry-points"), 2,
                    "no hsv_mask or hsv_hysteresis stage")
    _one_error_line(cli("tune", tmp_path / "none.png", "--roi", "1,1,5,5"), 3, "no such image")
    _one_error_line(cli("tune", still), 2, "give --roi")
    _one_error_line(cli("tune", still, "--roi", "1,1,5,5", "--truth", TRUTH / "images.jsonl"),
                    2, "not both")


# ------------------------------------------------------------------ --truth


def test_search_improves_a_deliberately_bad_start(cli, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(PAPER.read_text().replace("min_radius_px: 10", "min_radius_px: 35")
                   .replace("[0, 100, 20]", "[0, 200, 20]")
                   .replace("[175, 100, 20]", "[175, 200, 20]"))
    tuned = tmp_path / "tuned.yaml"
    result = cli("tune", CLIP, "--truth", TRUTH / "red-obstacle.jsonl", "-p", bad,
                 "--evals", "24", "--stride", "3", "--out", tuned)
    assert result.code == 0, result.stderr
    lines = result.stdout.splitlines()
    start = float(lines[0].split()[2])
    best = float(lines[1].split()[2])
    assert lines[0].startswith("start F1") and lines[1].startswith("best  F1")
    assert start < 0.8 and best > start + 0.15
    # The whole clip (two thirds of it unseen by the search) agrees.
    before, after = tmp_path / "before.jsonl", tmp_path / "after.jsonl"
    assert cli("detect", CLIP, "-p", bad, "-q", "-o", before).code == 0
    assert cli("detect", CLIP, "-p", tuned, "-q", "-o", after).code == 0
    truth = TRUTH / "red-obstacle.jsonl"
    assert _scores(cli, after, truth)["f1"] > _scores(cli, before, truth)["f1"] + 0.15


def test_search_is_deterministic_whatever_the_memory_cap(cli, tmp_path: Path) -> None:
    outs = []
    for cache in ("0", "256"):
        out = tmp_path / f"tuned-{cache}.yaml"
        result = cli("tune", CLIP, "--truth", TRUTH / "red-obstacle.jsonl", "-p", PAPER,
                     "--param", "enclosing_circle.min_radius_px", "--evals", "6",
                     "--stride", "10", "--seed", "7", "--cache-mb", cache, "-o", out)
        assert result.code == 0, result.stderr
        outs.append(out.read_text())
        held = result.stdout.splitlines()[-2]
        assert held.startswith("frames: 15, " + ("0 held" if cache == "0" else "15 held"))
    assert outs[0] == outs[1]


def test_truth_search_bad_input(cli, tmp_path: Path) -> None:
    truth = TRUTH / "red-obstacle.jsonl"
    _one_error_line(cli("tune", CLIP, "--truth", truth, "-p", "person-hog"), 2,
                    "no mask or size parameter to search", "--param")
    _one_error_line(cli("tune", CLIP, "--truth", truth, "--budget-s", "0"), 2,
                    "--budget-s must be > 0")
    _one_error_line(cli("tune", CLIP, "--truth", truth, "-p", PAPER, "--param",
                        "enclosing_circle.min_radius"), 2, "no numeric parameter",
                    "min_radius_px")
    _one_error_line(cli("tune", CLIP, "--truth", truth, "-p", PAPER, "--param", "emit.label"),
                    2, "no numeric parameter")
    _one_error_line(cli("tune", CLIP, "--truth", TRUTH / "images.jsonl", "-p", PAPER,
                        "--evals", "2"), 2, "has no truth")
    _one_error_line(cli("tune", CLIP, "--truth", truth, "-p", PAPER, "--stride", "100000"), 2,
                    "hold no truth object", "--stride")
    _one_error_line(cli("tune", "udp://@:5000", "--truth", truth), 2, "live stream")
    _one_error_line(cli("tune", CLIP, "--truth", tmp_path / "none.jsonl"), 3,
                    "truth file not found")


def test_search_shows_a_progress_bar_on_a_terminal() -> None:
    code, stdout, screen = run_on_terminal(
        ["tune", str(CLIP), "--truth", str(TRUTH / "red-obstacle.jsonl"), "-p", str(PAPER),
         "--param", "enclosing_circle.min_radius_px", "--evals", "3", "--stride", "30"],
        {**os.environ, "NO_COLOR": "1", "COLUMNS": "120"})
    assert code == 0
    assert stdout.startswith("start F1"), "the bar never touches stdout"
    assert "tuning" in screen and "best F1" in screen and "/3" in screen


def test_tuned_files_keep_keys_yaml_would_read_as_booleans(cli, tmp_path: Path) -> None:
    """entry-points-paper says `on: edges`; the tuned copy must load and run the same."""
    out = tmp_path / "tuned.yaml"
    facades = SAMPLES / "facades"
    result = cli("tune", facades / "plain-3m.jpg", facades / "brick-bare-3m.jpg", "--truth",
                 TRUTH / "facades.jsonl", "-p", "entry-points-paper", "--evals", "3",
                 "-o", out)
    assert result.code == 0, result.stderr
    assert cli("validate", out).code == 0
    assert "on: edges" in out.read_text() or "'on': edges" in out.read_text()


def test_out_that_is_an_input_or_cannot_be_written_is_refused(cli, tmp_path: Path) -> None:
    still = tmp_path / "still.png"
    still.write_bytes((IMAGES / "04-rect-near.png").read_bytes())
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(PAPER.read_text())
    truth = tmp_path / "truth.jsonl"
    truth.write_text((TRUTH / "red-obstacle.jsonl").read_text())
    roi = ("--roi", "488,270,273,195")
    for out in (still, pipeline):
        before = out.read_bytes()
        _one_error_line(cli("tune", still, *roi, "-p", pipeline, "--out", out), 2,
                        "is one of the inputs")
        assert out.read_bytes() == before
    _one_error_line(cli("tune", CLIP, "--truth", truth, "-p", pipeline, "--evals", "2",
                        "--out", truth), 2, "is one of the inputs")
    assert truth.read_text() == (TRUTH / "red-obstacle.jsonl").read_text()
    _one_error_line(cli("tune", still, *roi, "-p", pipeline, "--out", tmp_path), 3,
                    "it is a folder")
    _one_error_line(cli("tune", CLIP, "--truth", truth, "-p", pipeline, "--seed", "-1"), 2,
                    "--seed")


def test_out_through_a_symlink_and_to_a_device(cli, tmp_path: Path) -> None:
    target = tmp_path / "real.yaml"
    link = tmp_path / "link.yaml"
    link.symlink_to(target)
    result = cli("tune", IMAGES / "04-rect-near.png", "--roi", "488,270,273,195",
                 "-p", PAPER, "--out", link)
    assert result.code == 0, result.stderr
    assert link.is_symlink() and "hsv_mask" in target.read_text()
    assert not list(tmp_path.glob(".*partial*"))
    # A file's permissions stay; a pipe named as /dev/fd/N (a shell's `>(...)`, /dev/stdout
    # in a pipeline) is written into, not resolved to a name that does not exist.
    target.chmod(0o600)
    assert cli("tune", IMAGES / "04-rect-near.png", "--roi", "488,270,273,195",
               "-p", PAPER, "--out", link).code == 0
    assert target.stat().st_mode & 0o777 == 0o600
    read_end, write_end = os.pipe()
    try:
        piped = cli("tune", IMAGES / "04-rect-near.png", "--roi", "488,270,273,195",
                    "-p", PAPER, "--out", f"/dev/fd/{write_end}")
    finally:
        os.close(write_end)
    with os.fdopen(read_end) as stream:
        assert piped.code == 0, piped.stderr
        assert "hsv_mask" in stream.read()
    # A FIFO (a shell's process substitution) is written through, not replaced by a file.
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received: list[str] = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_text()), daemon=True)
    reader.start()
    result = cli("tune", IMAGES / "04-rect-near.png", "--roi", "488,270,273,195",
                 "-p", PAPER, "--out", fifo)
    reader.join(timeout=30)
    assert result.code == 0, result.stderr
    assert fifo.is_fifo() and received and "hsv_mask" in received[0]
