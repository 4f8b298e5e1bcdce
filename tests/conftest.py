"""Shared fixtures: the repository's samples and running the CLI in-process or as a process."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from aerovis.cli.app import main

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "samples"
CLIP = SAMPLES / "red-obstacle.mp4"
CLIP_TRUTH = SAMPLES / "red-obstacle.truth.jsonl"
IMAGES = SAMPLES / "images"
IMAGES_TRUTH = SAMPLES / "images.truth.jsonl"
PIPELINES = REPO / "pipelines"

# A busy machine can stretch a test's run past the 10 s between plain progress lines, which
# would add lines to the stderr that tests check; the progress tests set their own interval.
os.environ.setdefault("AEROVIS_PROGRESS_INTERVAL_S", "3600")


def load_sample_script(name: str) -> ModuleType:
    """Import a renderer from samples/ (a folder of scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(name, SAMPLES / f"{name}.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    return module


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Every line of a JSON-lines file, parsed."""
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def frame_lines(text: str) -> list[dict[str, Any]]:
    """The frame records of JSON-lines output, without the event records (lines with an
    `event` key) that follow some of them."""
    records = (json.loads(line) for line in text.splitlines() if line.strip())
    return [r for r in records if "event" not in r]


def read_frames(path: Path) -> list[dict[str, Any]]:
    """The frame records of a JSON-lines file (see `frame_lines`)."""
    return frame_lines(path.read_text())


@dataclass
class CliResult:
    code: int
    stdout: str
    stderr: str

    @property
    def records(self) -> list[dict[str, Any]]:
        return [json.loads(line) for line in self.stdout.splitlines()]

    @property
    def frames(self) -> list[dict[str, Any]]:
        """The frame records, without the event records that follow some of them."""
        return [r for r in self.records if "event" not in r]


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]):
    """Run `aerovis ARGS...` in this process; returns exit code, stdout and stderr."""

    def run(*args: str | Path) -> CliResult:
        capsys.readouterr()
        try:
            main([str(a) for a in args])
        except SystemExit as exit_:
            code = int(exit_.code or 0)
        else:  # pragma: no cover - main always exits
            code = 0
        out, err = capsys.readouterr()
        return CliResult(code, out, err)

    return run


def run_process(*args: str | Path, **kwargs: Any) -> subprocess.CompletedProcess[str]:
    """Run the installed `aerovis` console script as a separate process."""
    env = {**os.environ, "NO_COLOR": "1"}
    command = [sys.executable, "-m", "aerovis", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=120,
                          **kwargs)


@pytest.fixture(scope="session")
def clip_truth() -> list[dict[str, Any]]:
    return read_jsonl(CLIP_TRUTH)
