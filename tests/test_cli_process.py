"""Behaviour that needs a real process: pipes that close early and Ctrl-C."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from terminal import run_on_terminal

from conftest import CLIP, frame_lines, run_process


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


def _run_on_a_terminal(*inputs: str, columns: int) -> tuple[int, str, str]:
    """Run detect with stderr on a pseudo-terminal of `columns` columns, in colour (the bar's
    empty part is drawn only in colour); (exit code, stdout, everything the terminal got)."""
    env = {k: v for k, v in os.environ.items() if k != "NO_COLOR"}
    return run_on_terminal(["detect", *inputs],
                           {**env, "COLUMNS": str(columns), "TERM": "xterm-256color"})


_ESCAPE = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def _screens(text: str) -> list[str]:
    """Each redraw of the bar, without colour codes."""
    return [_ESCAPE.sub("", part) for part in re.split(r"\r|\n|\x1b\[[0-9;]*[AK]", text)
            if "fps" in part]


def test_progress_bar_shows_on_a_terminal_only() -> None:
    code, stdout, text = _run_on_a_terminal(str(CLIP), columns=120)
    assert code == 0
    assert len(frame_lines(stdout)) == 150, "the bar never touches stdout"
    assert "fps" in text and "/150" in text and "left" in text
    assert "aerovis: 150 frames" in text


def test_the_bar_counts_inputs_and_keeps_its_width_at_80_columns(tmp_path: Path) -> None:
    long_name = tmp_path / ("a_rather_long_recording_name_from_the_second_flight_" * 2
                            + "of_the_day.mp4")
    long_name.symlink_to(CLIP)
    code, stdout, text = _run_on_a_terminal(str(CLIP), str(long_name), columns=80)
    assert code == 0 and len(frame_lines(stdout)) == 300
    screens = _screens(text)
    assert any(s.startswith("1/2 ") for s in screens)
    assert any(s.startswith("2/2 …") for s in screens), "a long name is cut, not the bar"
    assert all(len(s.rstrip()) <= 80 for s in screens)
    bar_cells = max(len(run) for s in screens for run in re.findall("[━╸╺]+", s))
    assert bar_cells >= 20
    assert any(re.search(r"\d:\d\d:\d\d left", s) for s in screens)


def _plain_progress(*args: str, interval: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "aerovis", "detect", *args],
        capture_output=True, text=True, timeout=120,
        env={**os.environ, "AEROVIS_PROGRESS_INTERVAL_S": interval},
    )


def test_a_log_gets_a_plain_progress_line_every_interval() -> None:
    result = _plain_progress(str(CLIP), str(CLIP), "--max-frames", "60", interval="0.2")
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if "progress:" in line]
    assert len(lines) >= 2
    pattern = re.compile(r"aerovis: progress: input ([12])/2 \S+: (\d+)/60 frames "
                         r"\((\d+)/120 in all\), [\d.]+ frames/s, \d:\d\d:\d\d left")
    matches = [pattern.fullmatch(line) for line in lines]
    assert all(matches), lines
    overall = [int(m[3]) for m in matches if m]
    assert overall == sorted(overall) and overall[-1] <= 120
    assert result.stderr.strip().splitlines()[-1].startswith("aerovis: 120 frames")


def test_plain_progress_waits_its_interval_and_is_off_with_quiet() -> None:
    short = _plain_progress(str(CLIP), "--max-frames", "30", interval="30")
    assert short.returncode == 0 and "progress:" not in short.stderr
    quiet = _plain_progress(str(CLIP), "--max-frames", "30", "-q", interval="0.01")
    assert quiet.returncode == 0 and quiet.stderr == ""


@pytest.mark.parametrize("interval", ["soon", "0", "-5", "nan"])
def test_a_bad_progress_interval_is_a_usage_error(interval: str) -> None:
    result = _plain_progress(str(CLIP), "--max-frames", "3", interval=interval)
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.count("\n") == 1
    assert "AEROVIS_PROGRESS_INTERVAL_S must be a number of seconds above 0" in result.stderr


def test_sigterm_during_any_command_exits_143_with_one_line() -> None:
    """Outside detect's own stop-after-the-frame handling, SIGTERM still ends with one line."""
    script = ("import time\nfrom aerovis.cli import app\n"
              "app.app.command('wait')(lambda: (print('ready', flush=True), time.sleep(60)))\n"
              "app.main(['wait'])\n")
    process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    assert process.stdout is not None and process.stdout.readline() == "ready\n"
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 143
    assert stderr == "aerovis: error: terminated by SIGTERM\n"
