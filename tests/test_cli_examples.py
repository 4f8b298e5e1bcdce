"""The shell examples in cli/examples work as their comments say."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from conftest import REPO

GATE = REPO / "cli" / "examples" / "gate-on-golden.sh"
TRUTH = "samples/truth/red-obstacle.jsonl"
GOLDEN = "samples/golden/red-obstacle.jsonl"


def _gate(*args: str | Path, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["bash", str(GATE), *map(str, args)], cwd=REPO, capture_output=True,
                          text=True, timeout=120, env={**os.environ, **env})


def test_gate_passes_against_the_truth() -> None:
    result = _gate("samples/red-obstacle.mp4", TRUTH)
    assert result.returncode == 0, result.stderr
    assert "gate passed" in result.stderr
    assert "obstacle" in result.stdout


def test_gate_passes_against_the_golden_output() -> None:
    result = _gate("samples/red-obstacle.mp4", GOLDEN, MIN_RECALL="0.99")
    assert result.returncode == 0, result.stderr


def test_gate_fails_with_exit_5_when_a_change_loses_recall(tmp_path: Path) -> None:
    changed = tmp_path / "stricter.yaml"
    text = (REPO / "pipelines" / "red-obstacle-paper.yaml").read_text()
    changed.write_text(text.replace("min_radius_px: 10", "min_radius_px: 30"))
    result = _gate("samples/red-obstacle.mp4", TRUTH, changed)
    assert result.returncode == 5
    assert result.stderr.strip().splitlines()[-1].startswith(
        "aerovis: error: gate failed: obstacle recall")


def test_gate_fails_on_an_unreadable_flight(tmp_path: Path) -> None:
    result = _gate(tmp_path / "missing.mp4", TRUTH)
    assert result.returncode == 3
    assert "no such file or folder" in result.stderr


def test_gate_fails_on_a_truth_of_another_flight(tmp_path: Path) -> None:
    result = _gate("samples/red-obstacle.mp4", "samples/truth/images.jsonl")
    assert result.returncode == 2
    assert "has no truth" in result.stderr
