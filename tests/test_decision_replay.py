"""The decision stages (`track`, `time_to_contact`, `steering`, `events`) give the outputs
they gave before their speed-up, on stored detections.

samples/golden/decision-replay.json.gz holds what the detection stages of
`red-obstacle-track` found on four clips (the ten-obstacle swarm of
benchmarks/tracks_events.py, the shipped tracks-crossing.mp4 and tracks-approach.mp4, the
approach of seed 41) and what the decision stages made of them, written by
`benchmarks/decision_replay.py --write-golden` with the code as it was before (its accuracy
is what tests/test_track.py and tests/test_ttc.py score). Replaying the stored detections
involves no decoding, so the comparison holds on any machine: the same track ids, ages and
events at the same frames, numbers within 1e-6 relative. A change meant to alter these
outputs regenerates the file with that command and says why.
"""

from __future__ import annotations

import gzip
import json
import sys
from typing import Any

import pytest

from aerovis.pipeline.loader import load_pipeline_file

from conftest import REPO, SAMPLES

sys.path.insert(0, str(REPO / "benchmarks"))
import decision_replay

GOLDEN = SAMPLES / "golden" / "decision-replay.json.gz"
CLIPS = ("swarm", "crossing", "approach", "ttc-41")


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    return json.loads(gzip.decompress(GOLDEN.read_bytes()))


def _replayed(frames: list[dict[str, Any]], clip: str, **track: Any) -> list[dict[str, Any]]:
    spec = load_pipeline_file(REPO / "pipelines" / "red-obstacle-track.yaml",
                              hfov_deg=decision_replay.HFOV_DEG)
    stages = [s for s in spec.stages if s.name in decision_replay.DECISION_STAGES]
    if track:
        first = stages[0]
        stages[0] = type(first)(first.params.model_copy(update=track), first.setup)
    outputs, _ = decision_replay.replay(stages, frames, clip)
    return decision_replay._plain(outputs)


@pytest.mark.parametrize("clip", CLIPS)
def test_the_decision_stages_give_their_earlier_outputs(golden: dict[str, Any],
                                                        clip: str) -> None:
    stored = golden[clip]
    expected = stored["outputs"]
    found = decision_replay.differences(expected, _replayed(stored["frames"], clip), clip)
    assert not found, f"{len(found)} fields differ, the first: {found[:5]}"
    # what is compared is the stages' real work: ids, times to contact and events
    detections = [d for frame in expected for d in frame["detections"]]
    assert sum(d["track_id"] is not None for d in detections) > 0.8 * len(detections)
    assert all(len(d["offset"]) == 2 and len(d["angle_deg"]) == 2 for d in detections)
    events = {e["event"] for frame in expected for e in frame["events"]}
    assert events >= {"appeared", "cleared"}
    if clip != "crossing":  # objects flying across, none approaching, have no ttc_s
        assert sum(d["ttc_s"] is not None for d in detections) > 0.15 * len(detections)
    if clip in ("approach", "ttc-41"):
        assert "approach" in events


def test_the_comparison_sees_a_changed_tracker(golden: dict[str, Any]) -> None:
    """The same replay with `min_hits: 2` confirms tracks a frame earlier: the comparison
    must say so (it is not blind to the stages' outputs)."""
    stored = golden["crossing"]
    found = decision_replay.differences(stored["outputs"],
                                        _replayed(stored["frames"], "crossing", min_hits=2))
    assert any("track_id" in line for line in found)
    assert any("events" in line for line in found)


def test_numbers_within_the_tolerance_are_the_same() -> None:
    assert not decision_replay.differences({"ttc_s": 1.0}, {"ttc_s": 1.0 + 1e-9})
    assert decision_replay.differences({"ttc_s": 1.0}, {"ttc_s": 1.00001})
    assert decision_replay.differences({"ttc_s": None}, {"ttc_s": 1.0})
    assert decision_replay.differences({"track_id": 3}, {"track_id": 4})
    assert decision_replay.differences([{"event": "appeared"}], [])
