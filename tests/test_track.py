"""`track`: stable ids through crossings and occlusions, on boxes and on rendered clips."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from aerovis.frame import Detection, Frame
from aerovis.stages.base import FrameContext, StageSetup
from aerovis.stages.track import Track, TrackParams
from aerovis.tracking.tracker import Tracker, TrackerSettings

from mot_eval import score
from tracks_samples import SHIPPED, render_held_out, truth_of

SETTINGS = TrackerSettings(min_hits=3, max_age_frames=15, max_age_s=None, min_iou=0.1,
                           max_distance_diag=1.0)
FRAME = (1280, 720)


def _run(tracker: Tracker, frames: list[list[tuple[float, float, float, float]]],
         fps: float = 30.0, indices: list[int] | None = None) -> list[list[int | None]]:
    ids = []
    for k, boxes in enumerate(frames):
        index = indices[k] if indices else k
        ids.append([m.track_id for m in tracker.step(index, index / fps, boxes, FRAME)])
    return ids


def test_an_id_is_reported_after_min_hits_and_kept_while_the_object_moves() -> None:
    frames = [[(100.0 + 8 * i, 300.0, 40.0, 30.0)] for i in range(20)]
    ids = _run(Tracker(SETTINGS, [1]), frames)
    assert ids[:2] == [[None], [None]]
    assert all(i == [1] for i in ids[2:])


def test_an_object_hidden_for_a_few_frames_comes_back_with_its_id() -> None:
    frames = [[(100.0 + 10 * i, 300.0, 40.0, 30.0)] if not 10 <= i < 18 else []
              for i in range(30)]
    ids = _run(Tracker(SETTINGS, [1]), frames)
    assert [i for i in ids[18:] if i] == [[1]] * 12


def test_a_track_unseen_longer_than_max_age_is_dropped() -> None:
    frames = [[(100.0, 300.0, 40.0, 30.0)] if not 5 <= i < 25 else [] for i in range(30)]
    ids = _run(Tracker(SETTINGS, [1]), frames)
    assert ids[25] == [None] and ids[27] == [2]


def test_max_age_s_drops_a_track_after_that_long() -> None:
    settings = TrackerSettings(3, 1000, 0.2, 0.1, 1.0)
    frames = [[(100.0, 300.0, 40.0, 30.0)] if not 5 <= i < 14 else [] for i in range(20)]
    ids = _run(Tracker(settings, [1]), frames)
    assert ids[14] == [None]  # unseen 0.3 s > 0.2 s: a new track


def test_two_objects_that_cross_keep_their_ids() -> None:
    frames = []
    for i in range(40):
        a = (200.0 + 12 * i, 300.0, 40.0, 40.0)
        b = (680.0 - 12 * i, 310.0, 40.0, 40.0)
        frames.append([b, a] if i % 2 else [a, b])  # order of detections does not matter
    ids = _run(Tracker(SETTINGS, [1]), frames)
    left_mover = [i[1] if k % 2 else i[0] for k, i in enumerate(ids)]
    right_mover = [i[0] if k % 2 else i[1] for k, i in enumerate(ids)]
    assert set(left_mover[2:]) == {1} and set(right_mover[2:]) == {2}


def test_frames_dropped_on_a_live_stream_only_lengthen_the_step() -> None:
    indices = [0, 1, 2, 3, 9, 10, 16, 17, 18, 25]  # gaps of 5 and 6 frames
    frames = [[(100.0 + 6 * i, 300.0, 40.0, 30.0)] for i in indices]
    ids = _run(Tracker(SETTINGS, [1]), frames, indices=indices)
    assert all(i == [1] for i in ids[2:])


def _context(index: int, boxes: list[tuple[int, int, int, int]],
             t: float | None = None) -> FrameContext:
    image = np.zeros((720, 1280, 3), np.uint8)
    frame = Frame("s", index, index / 30 if t is None else t, image)
    ctx = FrameContext(frame=frame, image=image)
    ctx.detections = [Detection("obstacle", b, (b[0] + b[2] / 2, b[1] + b[3] / 2),
                                float(b[2] * b[3])) for b in boxes]
    return ctx


def test_the_stage_adds_id_age_and_velocity_and_resets_per_source() -> None:
    stage = Track(TrackParams(), StageSetup(base_dir=Path.cwd()))
    for i in range(5):
        ctx = _context(i, [(100 + 10 * i, 300, 40, 30)])
        stage.process(ctx)
    extra = ctx.detections[0].extra
    assert extra["track_id"] == 1 and extra["age_frames"] == 5
    assert extra["velocity_px_s"][0] == pytest.approx(300, rel=0.15)  # 10 px a frame at 30 fps
    assert abs(extra["velocity_px_s"][1]) < 20
    stage.reset()
    ctx = _context(0, [(100, 300, 40, 30)])
    stage.process(ctx)
    assert ctx.detections[0].extra["track_id"] is None


def test_labels_are_tracked_apart() -> None:
    stage = Track(TrackParams(min_hits=1), StageSetup(base_dir=Path.cwd()))
    ctx = _context(0, [(100, 300, 40, 30), (100, 300, 40, 30)])
    ctx.detections[1].label = "person"
    stage.process(ctx)
    assert sorted(d.extra["track_id"] for d in ctx.detections) == [1, 2]


# ------------------------------------------------------------------ rendered clips

@pytest.fixture(scope="module")
def held_out_crossing(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return render_held_out(tmp_path_factory.mktemp("tracks"), "crossing")


def _detect(cli, clip: Path, *extra: str) -> list[dict[str, Any]]:
    result = cli("detect", clip, "-p", "red-obstacle-track", "-q", *extra)
    assert result.code == 0, result.stderr
    return [json.loads(line) for line in result.stdout.splitlines()]


def _offset_ids(records: list[dict[str, Any]], truth: list[dict[str, Any]], offset: int):
    """Copies with every track and truth id shifted, so that clips can be scored together."""
    records = [{**r, "detections": [{**d, "track_id": None if d.get("track_id") is None
                                     else d["track_id"] + offset} for d in r["detections"]]}
               for r in records if "event" not in r]
    truth = [{**row, "objects": [{**o, "id": o["id"] + offset} for o in row["objects"]]}
             for row in truth]
    return records, truth


def test_crossing_clips_meet_the_tracking_goals(cli, held_out_crossing) -> None:
    """MOTA >= 0.95 and at most one id switch per 300 frames over the shipped clip and a
    held-out render together; each clip alone at least 0.94 (re-rendered pixels differ a
    little from machine to machine, and one clip is 300 frames: a frame is 0.2 %)."""
    all_records: list[dict[str, Any]] = []
    all_truth: list[dict[str, Any]] = []
    for k, clip in enumerate([SHIPPED["crossing"], *held_out_crossing]):
        records, truth = _detect(cli, clip), truth_of(clip)
        result = score(records, truth)
        print(clip.name, result)
        assert result.mota >= 0.94, result
        assert result.id_switches <= max(1, result.frames // 300), result
        shifted = _offset_ids(records, truth, 1000 * k)
        all_records += shifted[0]
        all_truth += shifted[1]
    combined = score(all_records, all_truth)
    print("together", combined)
    assert combined.mota >= 0.95
    assert combined.id_switches <= combined.frames // 300


def test_the_truth_has_crossings_and_occlusions() -> None:
    """The clips exercise what the goals are about: an object hidden and seen again, and
    two objects overlapping in the picture."""
    truth = truth_of(SHIPPED["crossing"])
    seen: dict[int, list[int]] = {}
    overlaps = 0
    for row in truth:
        for obj in row["objects"]:
            seen.setdefault(obj["id"], []).append(row["frame"])
        boxes = [o["bbox"] for o in row["objects"]]
        overlaps += any(a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3]
                        and b[1] < a[1] + a[3] for i, a in enumerate(boxes) for b in boxes[:i])
    hidden = [k for k, frames in seen.items()
              if any(b - a > 1 for a, b in itertools.pairwise(frames))]
    assert len(seen) >= 3 and hidden and overlaps >= 3
