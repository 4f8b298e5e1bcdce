"""`aerovis eval` on the samples: known scores, gates, and every bad input with its exit code."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from aerovis.evaluation.matching import iou, match_frame
from aerovis.evaluation.records import Box

from conftest import CLIP, IMAGES, REPO, SAMPLES, read_jsonl, run_process

TRUTH = SAMPLES / "truth"
CLIP_RECORDS = TRUTH / "red-obstacle.jsonl"
GOLDEN = SAMPLES / "golden" / "red-obstacle.jsonl"


def _one_error_line(result, code: int, *words: str) -> None:
    assert result.code == code, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aerovis: error: "), result.stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.fixture(scope="module")
def paper_on_clip(tmp_path_factory) -> Path:
    """The paper pipeline's detections on the sample clip, written by `aerovis detect`."""
    from aerovis.cli.app import main

    out = tmp_path_factory.mktemp("eval") / "paper.jsonl"
    with pytest.raises(SystemExit) as exit_:
        main(["detect", str(CLIP), "-p", "red-obstacle-paper", "-q", "--out", str(out)])
    assert exit_.value.code == 0
    return out


def _scores(cli, *args: str | Path) -> dict:
    result = cli("eval", *args, "--json")
    assert result.code == 0, result.stderr
    return json.loads(result.stdout)


def test_paper_pipeline_on_the_clip_has_full_recall_and_no_false_obstacle(cli, paper_on_clip):
    scores = _scores(cli, paper_on_clip, CLIP_RECORDS)
    truth = read_jsonl(CLIP_RECORDS)
    objects = sum(len(r["detections"]) for r in truth)
    assert scores["frames"] == len(truth)
    assert scores["empty_frames"] == sum(not r["detections"] for r in truth) >= 20
    (row,) = scores["labels"]
    assert row["label"] == "obstacle"
    assert (row["truth"], row["detected"], row["matched"]) == (objects, objects, objects)
    assert row["recall"] == 1.0 and row["precision"] == 1.0 and row["f1"] == 1.0
    assert row["false_on_empty"] == 0
    assert row["center_error_median_px"] < 1.0 and row["center_error_p95_px"] < 2.0
    assert row["area_error_mean"] is None  # the obstacle truth has no area_m2


def test_centre_matching_agrees_on_the_clip(cli, paper_on_clip) -> None:
    scores = _scores(cli, paper_on_clip, CLIP_RECORDS, "--match", "center")
    assert scores["match"] == "center" and scores["all"]["recall"] == 1.0


def test_a_golden_output_serves_as_truth(cli, tmp_path: Path) -> None:
    """The golden file is the default pipeline's output: a fresh run scores perfectly on it,
    within rounding (a machine with other SIMD paths may move a centre by a fraction)."""
    fresh = tmp_path / "default.jsonl"
    assert cli("detect", CLIP, "-q", "--out", fresh).code == 0
    row = _scores(cli, fresh, GOLDEN)["all"]
    assert row["f1"] == 1.0 and row["center_error_p95_px"] < 0.5


def test_terminal_table_names_the_scores(cli, paper_on_clip) -> None:
    result = cli("eval", paper_on_clip, CLIP_RECORDS)
    assert result.code == 0, result.stderr
    truth = read_jsonl(CLIP_RECORDS)
    empty = sum(not r["detections"] for r in truth)
    assert f"{len(truth)} frames ({empty} without truth objects)" in result.stdout
    line = next(x for x in result.stdout.splitlines() if x.strip().startswith("obstacle"))
    objects = str(len(truth) - empty)
    assert line.split()[1:7] == [objects, objects, objects, "1.000", "1.000", "1.000"]


def test_a_stricter_pipeline_loses_recall(cli, tmp_path: Path) -> None:
    strict = tmp_path / "strict.yaml"
    strict.write_text((REPO / "pipelines" / "red-obstacle-paper.yaml").read_text()
                      .replace("min_radius_px: 10", "min_radius_px: 30"))
    det = tmp_path / "det.jsonl"
    assert cli("detect", CLIP, "-p", strict, "-q", "-o", det).code == 0
    row = _scores(cli, det, CLIP_RECORDS)["all"]
    assert row["precision"] == 1.0 and 0.3 < row["recall"] < 0.95
    failed = cli("eval", det, CLIP_RECORDS, "--min-recall", "0.95")
    _one_error_line(failed, 5, "gate failed", "obstacle recall", "--min-recall 0.95")
    assert "obstacle" in failed.stdout  # the scores are printed before the gate fails


def test_detections_from_a_pipe(paper_on_clip) -> None:
    result = run_process("eval", "-", CLIP_RECORDS, "--min-recall", "0.99",
                         input=paper_on_clip.read_text())
    assert result.returncode == 0, result.stderr
    assert "gate passed" in result.stderr


def test_gates_pass_and_say_so(cli, paper_on_clip) -> None:
    result = cli("eval", paper_on_clip, CLIP_RECORDS, "--min-recall", "0.99",
                 "--min-precision", "0.99")
    assert result.code == 0, result.stderr
    assert "gate passed" in result.stderr


STILLS = ("01-disc-near.png", "02-rect-far.png", "03-clutter-only.png", "04-rect-near.png")


def test_stills_match_by_file_name_whatever_the_folder(cli, tmp_path: Path) -> None:
    folder = tmp_path / "elsewhere" / "images"
    folder.mkdir(parents=True)
    for name in STILLS:
        shutil.copy(IMAGES / name, folder / name)
    det = tmp_path / "images.jsonl"
    assert cli("detect", folder, "-p", "red-obstacle-paper", "-q", "-o", det).code == 0
    scores = _scores(cli, det, TRUTH / "images.jsonl", "--subset")
    assert scores["sources"] == 4 and scores["empty_frames"] == 1
    assert scores["all"]["recall"] == 1.0 and scores["all"]["false_on_empty"] == 0


def test_entry_points_on_the_facades(cli, tmp_path: Path) -> None:
    det = tmp_path / "facades.jsonl"
    facades = SAMPLES / "facades"
    assert cli("detect", facades, "-p", "entry-points", "-q", "-o", det).code == 0
    scores = _scores(cli, det, TRUTH / "facades.jsonl", "--match", "center")
    labels = {row["label"]: row for row in scores["labels"]}
    assert set(labels) == {"window", "hole"}
    assert labels["window"]["recall"] >= 0.97 and labels["window"]["precision"] >= 0.97
    windows = _scores(cli, det, TRUTH / "facades.jsonl", "--label", "window")
    assert [row["label"] for row in windows["labels"]] == ["window"]
    assert windows["all"]["truth"] == labels["window"]["truth"]
    typo = cli("eval", det, TRUTH / "facades.jsonl", "--label", "windows")
    assert "label 'windows' is in neither file (labels there: hole, window)" in typo.stderr
    no_area = cli("eval", det, TRUTH / "facades.jsonl", "--max-area-error", "0.05")
    _one_error_line(no_area, 5, "no matched detection has area_m2", "--calibration")


def test_area_gate_on_a_calibrated_facade(cli, tmp_path: Path) -> None:
    det = tmp_path / "plain-3m.jsonl"
    assert cli("detect", SAMPLES / "facades" / "plain-3m.jpg", "-p", "entry-points", "-q",
               "-c", REPO / "calibrations" / "sample-1280x720.yaml", "--distance", "3",
               "-o", det).code == 0
    args = (det, TRUTH / "facades.jsonl", "--subset")
    row = _scores(cli, *args)["all"]
    (truth,) = [r for r in read_jsonl(TRUTH / "facades.jsonl")
                if r["source"].endswith("plain-3m.jpg")]
    assert row["truth"] == row["matched"] == len(truth["detections"])
    assert row["area_error_mean"] < 0.03
    assert cli("eval", *args, "--max-area-error", "0.03").code == 0
    _one_error_line(cli("eval", *args, "--max-area-error", "0.0001"), 5, "area error")


def test_eval_without_truth_counts_the_detections(cli, paper_on_clip) -> None:
    result = cli("eval", paper_on_clip, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["frames"] == 150 and summary["frames_with_detections"] == 120
    assert summary["labels"] == [{"label": "obstacle", "detections": 120, "frames": 120}]


# ------------------------------------------------------------------ matching rules


def test_iou_of_boxes() -> None:
    assert iou((0, 0, 10, 10), (0, 0, 10, 10)) == 1.0
    assert iou((0, 0, 10, 10), (5, 0, 10, 10)) == pytest.approx(50 / 150)
    assert iou((0, 0, 10, 10), (10, 0, 10, 10)) == 0.0


def test_matching_is_one_to_one_best_first() -> None:
    truth = [Box("a", (0, 0, 10, 10), (5, 5)), Box("a", (12, 0, 10, 10), (17, 5))]
    found = [Box("a", (1, 0, 10, 10), (6, 5)), Box("a", (0, 0, 10, 10), (5, 5))]
    result = match_frame(truth, found, "iou", 0.5)
    assert result.pairs == [(truth[0], found[1])]
    assert result.missed == [truth[1]] and result.false == [found[0]]
    by_centre = match_frame(truth, [Box("a", (13, 1, 2, 2), (14, 2))], "center")
    assert by_centre.pairs == [(truth[1], by_centre.pairs[0][1])]


# ------------------------------------------------------------------ bad input


def _write(path: Path, *records: dict | str) -> Path:
    path.write_text("".join((r if isinstance(r, str) else json.dumps(r)) + "\n"
                            for r in records))
    return path


def _record(source: str, frame: int, *boxes: list[int]) -> dict:
    return {"source": source, "frame": frame, "t": None,
            "detections": [{"label": "obstacle", "bbox": b, "center": [b[0], b[1]],
                            "area_px": 1.0} for b in boxes]}


def test_malformed_truth_line_names_file_and_line(cli, tmp_path: Path) -> None:
    det = _write(tmp_path / "det.jsonl", _record("clip.mp4", 0))
    truth = _write(tmp_path / "truth.jsonl", _record("clip.mp4", 0), "{not json")
    _one_error_line(cli("eval", det, truth), 2, f"{truth}:2", "not JSON")
    truth = _write(tmp_path / "truth.jsonl", _record("clip.mp4", 0), "[" * 100_000)
    _one_error_line(cli("eval", det, truth), 2, f"{truth}:2", "nested too deep")
    empty_box = {"source": "clip.mp4", "frame": 0,
                 "detections": [{"label": "x", "bbox": [1, 2, 0, 5]}]}
    truth = _write(tmp_path / "truth.jsonl", empty_box)
    _one_error_line(cli("eval", det, truth), 2, f"{truth}:1", "w and h >= 1")
    bad_box = {"source": "clip.mp4", "frame": 0, "detections": [{"label": "x", "bbox": [1, 2]}]}
    truth = _write(tmp_path / "truth.jsonl", bad_box)
    _one_error_line(cli("eval", det, truth), 2, f"{truth}:1", "detections[0]", "bbox")


def test_truth_of_other_sources(cli, tmp_path: Path) -> None:
    det = _write(tmp_path / "det.jsonl", _record("samples/flight-1.mp4", 0))
    truth = _write(tmp_path / "truth.jsonl", _record("flight-2.mp4", 0))
    _one_error_line(cli("eval", det, truth), 2, "samples/flight-1.mp4", "has no truth")


def test_frames_missing_on_either_side(cli, tmp_path: Path) -> None:
    truth = _write(tmp_path / "truth.jsonl", _record("clip.mp4", 0), _record("clip.mp4", 1))
    short = _write(tmp_path / "short.jsonl", _record("x/clip.mp4", 0))
    _one_error_line(cli("eval", short, truth), 2, "lack 1 frame(s)", "--subset")
    assert cli("eval", short, truth, "--subset").code == 0
    long = _write(tmp_path / "long.jsonl", *(_record("clip.mp4", i) for i in range(3)))
    _one_error_line(cli("eval", long, truth), 2, "frame 2 of clip.mp4 has no truth record")
    other = _write(tmp_path / "other.jsonl", _record("clip.mp4", 0), _record("clip.mp4", 1),
                   _record("b.mp4", 0))
    _one_error_line(cli("eval", truth, other), 2, "no records of truth source b.mp4")


def test_a_frame_twice(cli, tmp_path: Path) -> None:
    det = _write(tmp_path / "det.jsonl", _record("clip.mp4", 0), _record("clip.mp4", 0))
    _one_error_line(cli("eval", det, det), 2, f"{det}:2", "appears twice")


@pytest.mark.parametrize("args, words", [
    (("--match", "centre"), ("unknown --match 'centre'", "iou, center")),
    (("--iou", "0"), ("--iou must be in (0, 1]",)),
    (("--iou", "1.5"), ("--iou must be in (0, 1]",)),
    (("--min-recall", "95"), ("--min-recall must be in 0..1",)),
    (("--max-area-error", "-1"), ("--max-area-error must be a number >= 0",)),
    (("--max-area-error", "nan"), ("--max-area-error must be a number >= 0",)),
    (("--max-area-error", "inf"), ("--max-area-error must be a number >= 0",)),
    (("--min-recall", "nan"), ("--min-recall must be in 0..1",)),
])
def test_bad_options(cli, paper_on_clip, args, words) -> None:
    _one_error_line(cli("eval", paper_on_clip, CLIP_RECORDS, *args), 2, *words)


def test_both_files_from_stdin(cli) -> None:
    _one_error_line(cli("eval", "-", "-"), 2, "cannot both be -")


def test_gates_without_truth(cli, paper_on_clip) -> None:
    _one_error_line(cli("eval", paper_on_clip, "--min-recall", "0.9"), 2, "need a TRUTH file")


def test_missing_files(cli, tmp_path: Path, paper_on_clip) -> None:
    _one_error_line(cli("eval", paper_on_clip, tmp_path / "none.jsonl"), 3,
                    "truth file not found")
    _one_error_line(cli("eval", tmp_path / "none.jsonl", CLIP_RECORDS), 3,
                    "detections file not found")
    empty = _write(tmp_path / "empty.jsonl", "")
    _one_error_line(cli("eval", empty, CLIP_RECORDS), 2, "has no frame records")


def test_a_file_that_is_not_utf8_is_named(cli, tmp_path: Path) -> None:
    latin = tmp_path / "latin.jsonl"
    latin.write_bytes(json.dumps(_record("caf\u00e9.mp4", 0), ensure_ascii=False)
                      .encode("latin-1") + b"\n")
    _one_error_line(cli("eval", latin, latin), 3, "not UTF-8 text (0xe9 at offset", "iconv")
