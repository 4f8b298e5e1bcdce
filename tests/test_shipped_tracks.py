"""The shipped pipelines with tracks and events: the default `red-obstacle` reports every
detection its detection stages find (tracks add fields, never remove a detection), images
of a folder are tracked apart, and `red-obstacle-track` detects as the default does."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import pytest
import yaml

from aerovis.frame import Frame
from aerovis.pipeline.loader import PipelineSpec, load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline

from conftest import CLIP, IMAGES, REPO, SAMPLES

DECISION_STAGES = ("track", "time_to_contact", "steering", "events")


def _split(name: str) -> tuple[PipelineSpec, PipelineSpec]:
    """A shipped pipeline and the same pipeline without its decision stages."""
    full = load_pipeline_file(resolve_pipeline(name))
    other = load_pipeline_file(resolve_pipeline(name))
    detection = PipelineSpec(other.name, other.description, other.path,
                             [s for s in other.stages if s.name not in DECISION_STAGES])
    assert len(detection.stages) < len(full.stages)
    return full, detection


def _frames(path: Path) -> Iterator[Frame]:
    capture = cv2.VideoCapture(str(path))
    index = 0
    while True:
        ok, image = capture.read()
        if not ok:
            return
        yield Frame(path.name, index, index / 30, image)
        index += 1


def _found(detections: list[Any]) -> list[tuple[Any, ...]]:
    return [(d.label, d.bbox, d.center, d.area_px) for d in detections]


@pytest.mark.parametrize("clip", [CLIP, SAMPLES / "field" / "exposure-drift.mp4",
                                  SAMPLES / "field" / "far-crf.mp4"],
                         ids=lambda p: p.name)
def test_the_default_reports_every_detection_its_detection_stages_find(clip: Path) -> None:
    """Recall cannot drop: on the same decoded frames in one process, the default with its
    tracks gives exactly the detections of its detection stages alone, each with its fields
    (`track_id` null until the third frame of a track)."""
    full, detection = _split("red-obstacle")
    with_tracks, alone = PipelineRunner(full), PipelineRunner(detection)
    with_tracks.start_source()
    alone.start_source()
    ids = []
    for frame in _frames(clip):
        tracked = with_tracks.process(frame)
        assert _found(tracked) == _found(alone.process(frame))
        for d in tracked:
            assert {"track_id", "ttc_s", "offset", "velocity_px_s"} <= set(d.extra)
            ids.append(d.extra["track_id"])
    assert ids.count(None) <= len(ids) / 2 and any(i is not None for i in ids)


def test_images_of_a_folder_are_tracked_apart(cli, tmp_path: Path) -> None:
    """Each image is its own source: five copies of one still give five detections with no
    track id and no event (a track over unrelated pictures would mean nothing); the same
    pictures as frames of one video are one track that appears."""
    still = cv2.imread(str(sorted(IMAGES.glob("*near*.png"))[0]))
    folder = tmp_path / "shots"
    folder.mkdir()
    for i in range(5):
        assert cv2.imwrite(str(folder / f"shot{i}.png"), still)
    result = cli("detect", folder, "-q")
    assert result.code == 0, result.stderr
    assert len(result.records) == 5, "no event lines"
    assert all(len(r["detections"]) == 1 and r["detections"][0]["track_id"] is None
               and r["detections"][0]["age_frames"] == 1 for r in result.records)
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline("red-obstacle")))
    runner.start_source()
    results = [runner.process_frame(Frame("one.mp4", i, i / 30, still)) for i in range(8)]
    assert results[-1].detections[0].extra["track_id"] == 1
    assert [e["event"] for r in results for e in r.events] == ["appeared"]


def test_a_new_source_mid_run_starts_the_stages_afresh() -> None:
    """The runner resets its stateful stages when the frames' source changes, also without
    `start_source` (images of one folder are one source object but many sources)."""
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline("red-obstacle")))
    image = cv2.imread(str(sorted(IMAGES.glob("*near*.png"))[0]))
    runner.start_source()
    for i in range(4):
        first = runner.process(Frame("a.mp4", i, i / 30, image))
    assert first[0].extra["track_id"] == 1
    second = runner.process(Frame("b.mp4", 4, 4 / 30, image))
    assert second[0].extra["track_id"] is None and second[0].extra["age_frames"] == 1


def _stages(name: str) -> list[dict[str, Any]]:
    text = (REPO / "pipelines" / f"{name}.yaml").read_text()
    return [s if isinstance(s, dict) else {s: {}} for s in yaml.safe_load(text)["stages"]]


def test_red_obstacle_track_detects_as_the_default_keeping_every_region() -> None:
    """`red-obstacle-track` is the default with every region kept (the default keeps the
    largest): the same detection stages and the same decision stages. When the default's
    detection changes, change red-obstacle-track's the same way."""
    default, multi = _stages("red-obstacle"), _stages("red-obstacle-track")
    assert len(default) == len(multi)
    for mine, theirs in zip(default, multi, strict=True):
        if "solid_regions" in mine:  # where the default picks its one region
            assert theirs["solid_regions"] == {**mine["solid_regions"], "keep": "all"}
            assert mine["solid_regions"].get("keep") == "largest"
        else:
            assert mine == theirs


def test_red_obstacle_track_follows_several_obstacles() -> None:
    """Several obstacles in one frame, each with its own id, where the default keeps one."""
    spec = load_pipeline_file(resolve_pipeline("red-obstacle-track"))
    runner = PipelineRunner(spec)
    runner.start_source()
    ids: set[int] = set()
    most = 0
    for frame in _frames(SAMPLES / "tracks-crossing.mp4"):
        detections = runner.process(frame)
        most = max(most, len(detections))
        ids |= {d.extra["track_id"] for d in detections if d.extra["track_id"] is not None}
    assert most >= 3 and len(ids) >= 3
