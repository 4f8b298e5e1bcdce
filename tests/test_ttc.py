"""`time_to_contact` and `steering`: against exact geometry and rendered approaches at known
speeds."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from aerovis.calibration import Calibration
from aerovis.frame import Detection, Frame
from aerovis.stages.base import FrameContext, StageSetup
from aerovis.stages.steering import Steering, SteeringParams
from aerovis.stages.ttc import fit_time_to_contact

from mot_eval import iou_distances
from tracks_samples import SHIPPED, render_held_out, truth_of

FOCAL_PX = 700.0  # samples/render.py's camera


def test_the_fit_is_exact_for_a_constant_speed_approach() -> None:
    times = np.arange(15) / 30
    distance = 4.0 - 1.5 * times  # 1.5 m/s from 4 m
    sizes = FOCAL_PX * 0.3 / distance
    assert fit_time_to_contact(times, sizes) == pytest.approx(distance[-1] / 1.5, rel=1e-9)


def test_the_fit_says_nothing_for_a_receding_or_jittering_object() -> None:
    times = np.arange(15) / 30
    assert fit_time_to_contact(times, 50.0 - times) is None  # shrinking
    rng = np.random.default_rng(3)
    jitter = 50.0 + rng.normal(0, 2.0, 15)
    assert fit_time_to_contact(times, jitter, max_slope_error=0.1) is None


def _calibration_file(folder: Path) -> Path:
    path = folder / "render-1280x720.yaml"
    path.write_text(Calibration((1280, 720), FOCAL_PX, FOCAL_PX).to_yaml())
    return path


def _matched(records: list[dict[str, Any]], truth: list[dict[str, Any]]):
    """(truth object, detection) pairs of fully visible objects, by box overlap."""
    frames = [r for r in records if "event" not in r]
    for record, row in zip(frames, truth, strict=True):
        found = record["detections"]
        if not found:
            continue
        distances = iou_distances([o["bbox"] for o in row["objects"]], [d["bbox"] for d in found])
        for i, obj in enumerate(row["objects"]):
            if obj["visible"] >= 0.99 and not np.isnan(distances[i]).all():
                yield obj, found[int(np.nanargmin(distances[i]))]


@pytest.fixture(scope="module")
def approach_clips(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return [SHIPPED["approach"], *render_held_out(tmp_path_factory.mktemp("approach"), "approach")]


def test_ttc_against_the_true_time_to_contact(cli, approach_clips) -> None:
    """The issue's goal: every estimate within 15 % of the truth while contact is 5 s or less
    away, on the shipped clip and two other seeds; the estimator says null rather than a
    wrong value (a merge, an occlusion, too little growth yet), at most a third of the time."""
    for clip in approach_clips:
        result = cli("detect", clip, "-p", "red-obstacle-track", "-q")
        assert result.code == 0, result.stderr
        records = [json.loads(line) for line in result.stdout.splitlines()]
        near, far, unknown = [], [], 0
        for obj, found in _matched(records, truth_of(clip)):
            if obj["ttc_s"] is None or obj["ttc_s"] > 5.0 or found.get("track_id") is None:
                continue
            if found["ttc_s"] is None:
                unknown += 1
                continue
            error = abs(found["ttc_s"] / obj["ttc_s"] - 1)
            (near if obj["ttc_s"] <= 2.0 else far).append(error)
        errors = near + far
        print(clip.name, f"{len(errors)} estimates, {unknown} null; p90 "
              f"{float(np.percentile(errors, 90)):.3f}; within 2 s: p95 "
              f"{float(np.percentile(near, 95)):.3f} max {max(near):.3f}; 2 to 5 s: p95 "
              f"{float(np.percentile(far, 95)):.3f} max {max(far):.3f}; median "
              f"{float(np.median(errors)):.3f}")
        assert len(near) >= 30 and len(far) >= 50 and unknown <= (len(errors) + unknown) / 3
        assert float(np.median(errors)) <= 0.05
        assert max(errors) <= 0.15


def test_a_merge_with_a_neighbour_gives_null_not_a_wrong_value() -> None:
    """Five frames where the blob is a third larger (merged with a neighbour) in a steady
    approach: those frames are null, and the frames after them are right again."""
    from aerovis.stages.ttc import TimeToContact, TimeToContactParams

    stage = TimeToContact(TimeToContactParams(), StageSetup(base_dir=Path.cwd()))
    image = np.zeros((720, 1280, 3), np.uint8)
    estimates = []
    for i in range(60):
        t = i / 30
        size = FOCAL_PX * 0.3 / (6.0 - 1.5 * t)  # 1.5 m/s from 6 m: contact at 4 s
        grown = size * (1.33 if 40 <= i < 45 else 1.0)
        ctx = FrameContext(frame=Frame("s", i, t, image), image=image)
        box = (600, 300, round(grown), round(grown))
        ctx.detections = [Detection("obstacle", box, (640.0, 340.0), grown * grown,
                                    {"track_id": 1})]
        stage.process(ctx)
        estimates.append((4.0 - t, ctx.detections[0].extra["ttc_s"]))
    assert all(ttc is None for _, ttc in estimates[40:45])
    after = [(true, ttc) for true, ttc in estimates[45:] if ttc is not None]
    assert len(after) >= 10 and all(abs(ttc / true - 1) < 0.05 for true, ttc in after)
    assert all(abs(ttc / true - 1) < 0.05 for true, ttc in estimates[20:40] if ttc is not None)


def test_distance_from_the_true_width_and_a_calibration(cli, tmp_path: Path) -> None:
    clip = SHIPPED["approach"]
    truth = truth_of(clip)
    width_m = next(o["width_m"] for row in truth for o in row["objects"] if o["id"] == 1)
    pipeline = tmp_path / "distance.yaml"
    pipeline.write_text((Path(__file__).parents[1] / "pipelines" / "red-obstacle-track.yaml")
                        .read_text().replace("time_to_contact: {window_s: 1.0}",
                                             f"time_to_contact: {{window_s: 1.0, "
                                             f"size_m: {width_m}}}"))
    result = cli("detect", clip, "-p", pipeline, "-c", _calibration_file(tmp_path), "-q")
    assert result.code == 0, result.stderr
    records = [json.loads(line) for line in result.stdout.splitlines()]
    errors = [abs(found["distance_m"] / obj["distance_m"] - 1)
              for obj, found in _matched(records, truth) if obj["id"] == 1]
    assert len(errors) > 50 and float(np.median(errors)) < 0.05
    assert float(np.percentile(errors, 95)) < 0.15


def test_distance_without_a_calibration_is_null_with_a_warning(cli, tmp_path: Path) -> None:
    pipeline = tmp_path / "distance.yaml"
    pipeline.write_text((Path(__file__).parents[1] / "pipelines" / "red-obstacle-track.yaml")
                        .read_text().replace("time_to_contact: {window_s: 1.0}",
                                             "time_to_contact: {size_m: 0.3}"))
    result = cli("detect", SHIPPED["approach"], "-p", pipeline, "--max-frames", "30")
    assert result.code == 0
    assert all(d["distance_m"] is None for r in result.records if "event" not in r
               for d in r["detections"])
    assert "no --calibration, so distance_m is null" in result.stderr


def _steer(setup: StageSetup, center: tuple[float, float]) -> dict[str, Any]:
    image = np.zeros((720, 1280, 3), np.uint8)
    ctx = FrameContext(frame=Frame("s", 0, 0.0, image), image=image)
    ctx.detections = [Detection("obstacle", (int(center[0]) - 20, int(center[1]) - 10, 40, 20),
                                center, 800.0)]
    Steering(SteeringParams(), setup).process(ctx)
    return ctx.detections[0].extra


def test_offsets_are_minus_one_to_one_from_the_image_centre() -> None:
    setup = StageSetup(base_dir=Path.cwd())
    assert _steer(setup, (639.5, 359.5))["offset"] == [0.0, 0.0]
    extra = _steer(setup, (1279.5, 0.0))
    assert extra["offset"] == pytest.approx([1.0, -359.5 / 360])
    assert extra["angle_deg"] is None


def test_angles_from_a_calibration_and_from_a_field_of_view() -> None:
    calibration = Calibration((1280, 720), FOCAL_PX, FOCAL_PX, cx_px=600.0, cy_px=350.0)
    extra = _steer(StageSetup(base_dir=Path.cwd(), calibration=calibration), (900.0, 200.0))
    assert extra["angle_deg"] == pytest.approx([math.degrees(math.atan(300 / FOCAL_PX)),
                                                math.degrees(math.atan(-150 / FOCAL_PX))])
    assert extra["size_deg"][0] == pytest.approx(math.degrees(2 * math.atan(20 / FOCAL_PX)))
    extra = _steer(StageSetup(base_dir=Path.cwd(), hfov_deg=90.0), (1279.5, 359.5))
    assert extra["angle_deg"][0] == pytest.approx(45.0, abs=0.1)
    calibration = Calibration((640, 360), FOCAL_PX / 2, FOCAL_PX / 2)  # scaled to the frames
    extra = _steer(StageSetup(base_dir=Path.cwd(), calibration=calibration), (939.5, 359.5))
    assert extra["angle_deg"][0] == pytest.approx(math.degrees(math.atan(300 / FOCAL_PX)))


def test_the_sample_window_keeps_rows_in_order_through_growth_and_drops() -> None:
    from aerovis.tracking.samples import SampleWindow

    window = SampleWindow(2, capacity=4)
    for i in range(10):
        window.append((i / 10, float(i)))
        window.drop_before(i / 10 - 0.25)  # keeps the last three rows
    assert len(window) == 3 and window.rows()[:, 1].tolist() == [7.0, 8.0, 9.0]
    assert window.rows(since=0.8)[:, 1].tolist() == [8.0, 9.0]
    for i in range(10, 30):  # more rows than the capacity, nothing dropped: it grows
        window.append((i / 10, float(i)))
    assert window.rows()[:, 1].tolist() == [float(v) for v in range(7, 30)]
    window.clear()
    assert len(window) == 0 and window.rows(since=0.0).shape == (0, 2)


def _hover_then_approach(start_s: float, frames: int = 1440) -> list[tuple[float, Any]]:
    """`time_to_contact` on one track that hovers 40 s in front of an obstacle (its size
    jittering by a pixel) and then flies at it at 1 m/s from 9 m; frame times from `start_s`.
    (true ttc or None, estimate) per frame."""
    from aerovis.stages.ttc import TimeToContact, TimeToContactParams

    stage = TimeToContact(TimeToContactParams(), StageSetup(base_dir=Path.cwd()))
    image = np.zeros((720, 1280, 3), np.uint8)
    rng = np.random.default_rng(12)
    hover = 1200
    found = []
    for i in range(frames):
        t = start_s + i / 30
        distance = 9.0 - max(i - hover, 0) / 30
        size = FOCAL_PX * 0.3 / distance + rng.normal(0, 0.4)
        ctx = FrameContext(frame=Frame("s", i, t, image), image=image)
        side = round(size)
        ctx.detections = [Detection("obstacle", (600, 300, side, side), (640.0, 340.0),
                                    size * size, {"track_id": 1})]
        stage.process(ctx)
        found.append((distance if i > hover else None, ctx.detections[0].extra["ttc_s"]))
    return found


def test_a_long_track_gives_the_same_estimates_whatever_its_clock() -> None:
    """Sums over a window lose precision when times are large: the window's times are kept
    from an origin that follows the track, so a track followed for 50 s from the start of
    a stream or ten hours into it gives the same estimates (and right ones)."""
    early, late = _hover_then_approach(0.0), _hover_then_approach(36000.0)
    assert [e is None for _, e in early] == [e is None for _, e in late]
    assert all(math.isclose(a, b, rel_tol=1e-6) for (_, a), (_, b) in zip(early, late, strict=True)
               if a is not None)
    hovering = [e for true, e in early[:1200]]
    assert sum(e is not None for e in hovering) < 0.02 * len(hovering)  # not approaching
    approach = [(true, e) for true, e in early if true is not None and true <= 5.0]
    estimated = [(true, e) for true, e in approach if e is not None]
    assert len(estimated) > 0.8 * len(approach)
    assert all(abs(e / true - 1) <= 0.15 for true, e in estimated)


def test_the_fit_from_sums_is_the_fit_of_the_samples() -> None:
    """Where the window's sums decide, they give what fitting the samples gives; with an
    outlier in the window they leave it to the per-sample fit."""
    from aerovis.stages.ttc import NEEDS_SAMPLES, fit_from_sums, robust_fit, sample_row
    from aerovis.tracking.samples import SampleWindow

    rng = np.random.default_rng(5)
    for trial in range(20):
        window = SampleWindow(10)
        origin = 100.0 * trial
        speed = rng.uniform(0.5, 2.0)
        for i in range(rng.integers(10, 60)):
            t = origin + i / 30
            size = FOCAL_PX * 0.4 / (8.0 - speed * i / 30) + rng.normal(0, 0.3)
            window.append(sample_row(t, size, size * 1.1 + rng.normal(0, 0.3), size, origin))
        rows = window.rows()
        fast = fit_from_sums(rows)
        slow = robust_fit(rows[:, 0], rows[:, [8, 1, 2]], rows[:, [5, 6, 7]])
        assert fast is not NEEDS_SAMPLES and fast is not None and slow is not None
        assert fast.ttc_s == pytest.approx(slow.ttc_s, rel=1e-9)
        assert (fast.slope_error, fast.spread) == pytest.approx(
            (slow.slope_error, slow.spread), rel=1e-6)
        rows[len(rows) // 2, 8] *= 1.3  # a merged blob: 30 % larger
        rows[len(rows) // 2, 5] = 1 / rows[len(rows) // 2, 8]
        assert fit_from_sums(rows) is NEEDS_SAMPLES
