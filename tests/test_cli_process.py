"""Behaviour that needs a real process: pipes that close early and Ctrl-C."""

from __future__ import annotations

import json
import os
import pty
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import CLIP, run_process


def test_console_script_and_module_agree() -> None:
    result = run_process("detect", CLIP, "-q", "--max-frames", "3")
    assert result.returncode == 0 and len(result.stdout.splitlines()) == 3
    assert run_process("--version").stdout.startswith("aerovis ")


def test_head_closing_the_pipe_ends_quietly() -> None:
    command = (f"{sys.executable} -m aerovis detect {CLIP} | head -1; "
               "echo \"status=${PIPESTATUS[0]}\" >&2")
    result = subprocess.run(["bash", "-c", command], capture_output=True, text=True,
                            timeout=120)
    assert len(result.stdout.splitlines()) == 1
    json.loads(result.stdout)
    assert result.stderr.strip().splitlines()[-1] == "status=0"
    assert "Traceback" not in result.stderr and "Broken pipe" not in result.stderr


@pytest.fixture(scope="module")
def many_frames(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """400 frames as PNGs: a run long enough to be stopped mid-way."""
    folder = tmp_path_factory.mktemp("many")
    image = np.full((720, 1280, 3), 90, np.uint8)
    cv2.circle(image, (640, 360), 80, (20, 20, 220), -1)
    for i in range(400):
        cv2.imwrite(str(folder / f"{i:04d}.png"), image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    return folder


@pytest.mark.parametrize(
    ("signum", "code", "said"),
    [(signal.SIGINT, 130, "(interrupted)"), (signal.SIGTERM, 143, "(terminated by SIGTERM)")],
    ids=["ctrl-c", "sigterm"],
)
def test_a_stop_signal_leaves_only_complete_lines_and_the_summary(
    many_frames: Path, signum: int, code: int, said: str,
) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "aerovis", "detect", str(many_frames)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "NO_COLOR": "1"},
    )
    assert process.stdout is not None
    first = process.stdout.readline()
    time.sleep(0.2)
    process.send_signal(signum)
    # Read through the same buffered file as readline() above (communicate() would read the
    # raw pipe and skip what that buffer already holds); stderr is a few lines at most.
    assert process.stderr is not None
    rest = process.stdout.read()
    stderr = process.stderr.read()
    process.wait(timeout=60)
    assert process.returncode == code, stderr
    lines = [first, *rest.splitlines(keepends=True)]
    assert all(line.endswith("\n") for line in lines)
    records = [json.loads(line) for line in lines]
    assert 1 <= len(records) < 400
    assert [r["frame"] for r in records] == list(range(len(records)))
    summary = stderr.strip().splitlines()[-1]
    assert summary.startswith(f"aerovis: {len(records)} frames, ") and summary.endswith(said)
    assert "Traceback" not in stderr


def test_progress_bar_shows_on_a_terminal_only() -> None:
    master, slave = pty.openpty()
    process = subprocess.Popen(
        [sys.executable, "-m", "aerovis", "detect", str(CLIP)],
        stdout=subprocess.PIPE, stderr=slave, text=True,
        env={**os.environ, "NO_COLOR": "1", "COLUMNS": "120"},
    )
    os.close(slave)
    chunks: list[bytes] = []

    def drain() -> None:  # keep reading so the child never blocks on a full terminal
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:
                return
            if not chunk:
                return
            chunks.append(chunk)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    stdout, _ = process.communicate(timeout=120)
    reader.join(timeout=10)
    os.close(master)
    screen = b"".join(chunks)
    assert process.returncode == 0
    assert len(stdout.splitlines()) == 150, "the bar never touches stdout"
    text = screen.decode(errors="replace")
    assert "fps" in text and "/150" in text
    assert "aerovis: 150 frames" in text
