"""The shell examples in cli/examples work as their comments say."""

from __future__ import annotations

import subprocess
from pathlib import Path

from conftest import REPO

GATE = REPO / "cli" / "examples" / "gate-on-golden.sh"


def _gate(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["bash", str(GATE), *map(str, args)], cwd=REPO, capture_output=True,
                          text=True, timeout=120)


def test_gate_passes_on_the_golden_output() -> None:
    result = _gate("samples/red-obstacle.mp4", "samples/golden/red-obstacle.jsonl")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("gate: 150 frame records match")


def test_gate_fails_when_a_pipeline_change_alters_detections(tmp_path: Path) -> None:
    changed = tmp_path / "stricter.yaml"
    text = (REPO / "pipelines" / "red-obstacle.yaml").read_text()
    stricter = text.replace("min_radius_of_width: 0.0025", "min_radius_of_width: 0.02")
    assert stricter != text
    changed.write_text(stricter)
    result = _gate("samples/red-obstacle.mp4", "samples/golden/red-obstacle.jsonl", changed)
    assert result.returncode == 1
    assert "frame records differ" in result.stderr


def test_gate_fails_on_an_unreadable_flight(tmp_path: Path) -> None:
    result = _gate(tmp_path / "missing.mp4", "samples/golden/red-obstacle.jsonl")
    assert result.returncode == 3
    assert "no such file or folder" in result.stderr
