"""Outputs: never an input, `-` is stdout, and a write that fails keeps complete lines."""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from aerovis.errors import UsageError
from aerovis.outputs import refuse_outputs_that_are_inputs, same_file

from conftest import CLIP, IMAGES, REPO, read_jsonl


def test_same_file_compares_files_not_spellings(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "v.png").write_bytes(b"x")
    (tmp_path / "sub").mkdir()
    (tmp_path / "link.png").symlink_to("v.png")
    os.link(tmp_path / "v.png", tmp_path / "hard.png")
    (tmp_path / "dangling.jsonl").symlink_to("sub/later.jsonl")
    assert same_file(Path("./v.png"), Path("v.png"))
    assert same_file(Path("sub/../v.png"), tmp_path / "v.png")
    assert same_file(Path("link.png"), Path("v.png"))
    assert same_file(Path("hard.png"), Path("v.png"))
    assert same_file(Path("dangling.jsonl"), Path("sub/later.jsonl"))  # neither exists yet
    (tmp_path / "copy.png").write_bytes(b"x")
    assert not same_file(Path("copy.png"), Path("v.png"))
    assert not same_file(Path("new.jsonl"), Path("v.png"))


def test_refusal_names_the_option_and_the_input(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "v.png").write_bytes(b"x")
    (tmp_path / "link.png").symlink_to("v.png")
    with pytest.raises(UsageError, match=r"--out link.png is one of the inputs \(it is v.png\)"):
        refuse_outputs_that_are_inputs([("--out", Path("link.png"))], [Path("v.png")])
    with pytest.raises(UsageError, match="named twice"):
        refuse_outputs_that_are_inputs([("--out", Path("a")), ("--out", Path("./a"))], [])
    refuse_outputs_that_are_inputs([("--out", Path("det.jsonl"))], [Path("v.png")])


def test_out_dash_is_stdout_beside_a_file(cli, tmp_path: Path) -> None:
    out = tmp_path / "det.jsonl"
    result = cli("detect", IMAGES, "--out", "-", "--out", out, "-q")
    assert result.code == 0, result.stderr
    assert not Path("-").exists()
    assert len(result.records) == 4 and read_jsonl(out) == result.records


def _limit_file_size(limit: int) -> None:
    """In the child: files larger than `limit` bytes cannot be written, like a full disk
    (SIGXFSZ keeps its default, which kills: aerovis itself must ignore it)."""
    signal.signal(signal.SIGXFSZ, signal.SIG_DFL)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


def test_a_disk_that_fills_up_mid_run_keeps_complete_lines_and_exits_3(tmp_path: Path) -> None:
    out = tmp_path / "det.jsonl"
    limit = 6000  # room for some of the clip's 150 records, not all
    result = subprocess.run(
        [sys.executable, "-m", "aerovis", "detect", str(CLIP), "--out", str(out)],
        capture_output=True, text=True, timeout=120, preexec_fn=lambda: _limit_file_size(limit),
        env={**os.environ, "NO_COLOR": "1"},
    )
    assert result.returncode == 3, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"aerovis: error: cannot write to {out}: ")
    assert "Traceback" not in result.stderr
    text = out.read_text()
    assert text.endswith("\n") and len(text) <= limit
    lines_written = [json.loads(line) for line in text.splitlines()]
    records = [r for r in lines_written if "event" not in r]  # events follow some frames
    assert 10 < len(records) < 150
    assert [r["frame"] for r in records] == list(range(len(records)))
    assert f"the {len(lines_written)} line(s) before it are complete" in lines[0]


def test_plain_aerovis_prints_the_help_and_exits_0(cli) -> None:
    result = cli()
    assert result.code == 0 and result.stderr == ""
    assert result.stdout.startswith("Usage: aerovis [OPTIONS] COMMAND")
    for command in ("detect", "calibrate", "validate", "stages", "pipelines", "models"):
        assert f"  {command} " in result.stdout


@pytest.mark.skipif(shutil.which("git") is None or not (REPO / ".git").exists(),
                    reason="not a git checkout")
def test_the_readmes_example_outputs_are_ignored_by_git() -> None:
    readme = (REPO / "README.md").read_text()
    outputs = set(re.findall(r"--out ([\w./-]+\.jsonl)", readme))
    outputs.add("calibrations/camera-1280x720.yaml")  # what the calibrate example writes
    assert "det.jsonl" in outputs
    for output in sorted(outputs):
        result = subprocess.run(["git", "check-ignore", "-q", output], cwd=REPO)
        assert result.returncode == 0, f"{output} is not in .gitignore"


def test_a_calibration_that_cannot_be_written_whole_leaves_the_old_one(tmp_path: Path) -> None:
    old = tmp_path / "cal.yaml"
    old.write_text("kept: true\n")
    result = subprocess.run(
        [sys.executable, "-m", "aerovis", "calibrate",
         str(REPO / "samples" / "facades" / "calibration-type1-1m.jpg"), "--area", "0.22",
         "--dist", "1", "--out", str(old), "--force"],
        capture_output=True, text=True, timeout=120, preexec_fn=lambda: _limit_file_size(100),
        env={**os.environ, "NO_COLOR": "1"},
    )
    assert result.returncode == 3, result.stderr
    assert result.stderr.startswith(f"aerovis: error: cannot write calibration {old}")
    assert len(result.stderr.splitlines()) == 1
    assert old.read_text() == "kept: true\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.yaml"]


def test_a_udp_target_that_refuses_every_datagram_is_named_once(cli, tmp_path: Path) -> None:
    """A broadcast address without SO_BROADCAST: every send fails the same way. One warning
    when it starts and one count at the end, not a line a frame; the file output is whole."""
    out = tmp_path / "det.jsonl"
    result = cli("detect", CLIP, "--max-frames", "20", "--out", "udp://255.255.255.255:9000",
                 "--out", out)
    assert result.code == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 2, result.stderr
    assert "frame 0: sending to udp://255.255.255.255:9000 failed" in warnings[0]
    records = read_jsonl(out)  # the frames' records and the events among them
    assert len([r for r in records if "event" not in r]) == 20
    assert warnings[1].startswith(f"aerovis: warning: {len(records)} records not sent")
