"""MAVLink out: a real pymavlink receiver on loopback decodes what aerovis sends."""

from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from aerovis.calibration import Calibration

from conftest import CLIP, read_jsonl

os.environ["MAVLINK20"] = "1"  # as aerovis speaks it
mavutil = pytest.importorskip("pymavlink.mavutil", reason="pip install 'aerovis[mavlink]'")

FOCAL_PX = 700.0


class Receiver:
    """A pymavlink UDP listener on a free loopback port, decoding on its own thread while
    aerovis sends (a socket buffer alone may overflow at hundreds of frames a second)."""

    def __init__(self) -> None:
        self.link = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
        self.port = self.link.port.getsockname()[1]
        self.messages: list[Any] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            message = self.link.recv_match(blocking=True, timeout=0.1)
            if message is not None and message.get_type() != "BAD_DATA":
                self.messages.append(message)

    def drain(self) -> list[Any]:
        """Every message received until none came for half a second."""
        count = -1
        while count != len(self.messages):
            count = len(self.messages)
            time.sleep(0.5)
        return list(self.messages)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.link.close()


@pytest.fixture
def receiver():
    listener = Receiver()
    yield listener
    listener.close()


def _calibration(folder: Path) -> tuple[Path, Calibration]:
    calibration = Calibration((1280, 720), FOCAL_PX, FOCAL_PX, cx_px=630.0, cy_px=365.0)
    path = folder / "cam-1280x720.yaml"
    path.write_text(calibration.to_yaml())
    return path, calibration


def test_landing_target_values_and_status_texts_reach_a_receiver(cli, receiver,
                                                                 tmp_path: Path) -> None:
    port = receiver.port
    calibration_file, calibration = _calibration(tmp_path)
    out = tmp_path / "out.jsonl"
    result = cli("detect", CLIP, "-p", "red-obstacle-track", "-c", calibration_file,
                 "--out", out, "--out", f"mavlink:udpout:127.0.0.1:{port}",
                 "--mavlink-target", "obstacle", "-q")
    assert result.code == 0, result.stderr
    messages = receiver.drain()
    lines = read_jsonl(out)
    frames = [r for r in lines if "event" not in r]
    events = [r for r in lines if "event" in r]

    heartbeats = [m for m in messages if m.get_type() == "HEARTBEAT"]
    assert heartbeats and heartbeats[0].type == mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert heartbeats[0].get_srcComponent() == mavutil.mavlink.MAV_COMP_ID_ONBOARD_COMPUTER

    targets = [m for m in messages if m.get_type() == "LANDING_TARGET"]
    seen = [r for r in frames if any(d["label"] == "obstacle" for d in r["detections"])]
    assert len(targets) == len(seen) > 100
    cx, cy = calibration.principal_point()
    for message, record in zip(targets, seen, strict=True):
        (found,) = record["detections"]  # one obstacle at a time in this clip
        u, v = found["center"]
        assert message.angle_x == pytest.approx(math.atan((u - cx) / FOCAL_PX), abs=1e-4)
        assert message.angle_y == pytest.approx(math.atan((v - cy) / FOCAL_PX), abs=1e-4)
        assert message.size_x == pytest.approx(2 * math.atan(found["bbox"][2] / 2 / FOCAL_PX),
                                               abs=1e-4)
        assert message.frame == mavutil.mavlink.MAV_FRAME_BODY_FRD
        assert message.position_valid == 0

    values: dict[str, list[float]] = {}
    for m in messages:
        if m.get_type() == "NAMED_VALUE_FLOAT":
            values.setdefault(m.name, []).append(m.value)
    assert len(values["obs_seen"]) == len(frames)
    assert sum(values["obs_seen"]) == len(seen)
    offsets = [d["offset"] for r in seen for d in r["detections"]]
    assert values["obs_x"] == pytest.approx([o[0] for o in offsets], abs=1e-5)
    assert values["obs_y"] == pytest.approx([o[1] for o in offsets], abs=1e-5)
    ttcs = [d["ttc_s"] for r in seen for d in r["detections"] if d["ttc_s"] is not None]
    assert values["ttc_s"] == pytest.approx(ttcs, abs=1e-3)

    texts = [m.text for m in messages if m.get_type() == "STATUSTEXT"]
    assert len(texts) == len(events) == 11
    for text, event in zip(texts, events, strict=True):
        assert text.startswith(f"aerovis {event['event']} id {event['track_id']} obstacle")


def test_events_only_still_sends_every_frame_over_mavlink(cli, receiver, tmp_path) -> None:
    port = receiver.port
    result = cli("detect", CLIP, "-p", "red-obstacle-track", "--hfov-deg", "85",
                 "--events-only", "--out", f"mavlink:udpout:127.0.0.1:{port}",
                 "--mavlink-target", "obstacle", "-q", "--max-frames", "40")
    assert result.code == 0, result.stderr
    assert all("event" in r for r in result.records)
    messages = receiver.drain()
    assert sum(m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "obs_seen"
               for m in messages) == 40
    focal = 640 / math.tan(math.radians(85) / 2)
    first = next(m for m in messages if m.get_type() == "LANDING_TARGET")
    assert abs(first.angle_x) < math.atan(640 / focal)


@pytest.mark.parametrize(("args", "message", "code"), [
    (["--out", "mavlink:udpout:127.0.0.1"], "malformed MAVLink address", 2),
    (["--out", "mavlink:udpout:127.0.0.1:99999"], "port 99999 is not 1..65535", 2),
    (["--out", "mavlink:udpout:no-such-host.invalid:14550"], "does not resolve", 2),
    (["--out", "mavlink:/dev/ttyNOSUCH9,57600"], "serial device /dev/ttyNOSUCH9 does not exist",
     3),
    (["--mavlink-target", "obstacle"], "--mavlink-target needs a MAVLink output", 2),
    (["--out", "mavlink:udpout:127.0.0.1:14550", "--mavlink-target", "obstacle"],
     "--mavlink-target needs the camera's angles; give --calibration FILE or --hfov-deg", 2),
])
def test_bad_mavlink_options(cli, tmp_path: Path, args: list[str], message: str,
                             code: int) -> None:
    out = tmp_path / "kept.jsonl"
    out.write_text("earlier\n")
    result = cli("detect", CLIP, "-p", "red-obstacle-track", "--out", out, *args)
    assert result.code == code, result.stderr
    assert message in result.stderr and result.stderr.count("\n") == 1
    assert "Traceback" not in result.stderr
    assert out.read_text() == "earlier\n"  # refused before any output was opened


def test_a_target_needs_a_pipeline_that_computes_angles(cli) -> None:
    result = cli("detect", CLIP, "-p", "red-obstacle-paper", "--out",
                 "mavlink:udpout:127.0.0.1:14550", "--mavlink-target", "obstacle",
                 "--hfov-deg", "80")
    assert result.code == 2
    assert "computes no angles; add a `steering` stage" in result.stderr


def test_without_pymavlink_the_message_gives_the_pip_command(cli, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pymavlink", None)
    result = cli("detect", CLIP, "-p", "red-obstacle-track",
                 "--out", "mavlink:udpout:127.0.0.1:14550", "--max-frames", "1")
    assert result.code == 2
    assert result.stderr.strip() == ("aerovis: error: MAVLink output needs pymavlink, which is "
                                     "not installed; pip install 'aerovis[mavlink]'")


def test_status_text_is_cut_to_fifty_characters(receiver) -> None:
    from aerovis.sinks.mavlink import MavlinkSink

    sink = MavlinkSink(f"mavlink:udpout:127.0.0.1:{receiver.port}", None, lambda m: None)
    sink.write({"source": "s", "frame": 3, "t": 0.1, "event": "a-very-long-flag-name" * 4,
                "value": True})
    sink.close()
    (text,) = [m.text for m in receiver.drain() if m.get_type() == "STATUSTEXT"]
    assert len(text) == 50 and text.startswith("aerovis a-very-long")
    assert json.dumps(text)


def test_a_target_label_the_pipeline_never_emits_is_warned_about(cli, tmp_path: Path) -> None:
    calibration_file, _ = _calibration(tmp_path)
    result = cli("detect", CLIP, "-p", "red-obstacle-track", "-c", calibration_file,
                 "--out", "mavlink:udpout:127.0.0.1:14999", "--mavlink-target", "Obstacle",
                 "--max-frames", "3", "--out", tmp_path / "det.jsonl")
    assert result.code == 0, result.stderr
    assert ("aerovis: warning: --mavlink-target 'Obstacle': pipeline red-obstacle-track emits "
            "no such label (it emits: obstacle)") in result.stderr


def test_a_scheme_in_capitals_is_the_same_output(cli, receiver, tmp_path: Path,
                                                 monkeypatch) -> None:
    # `MAVLINK:` used to be a file name: the run wrote a file called MAVLINK:udpout:...
    monkeypatch.chdir(tmp_path)
    result = cli("detect", CLIP, "-p", "red-obstacle-track", "--hfov-deg", "85", "-q",
                 "--out", f"MAVLINK:udpout:127.0.0.1:{receiver.port}",
                 "--mavlink-target", "obstacle", "--max-frames", "5")
    assert result.code == 0, result.stderr
    assert list(tmp_path.iterdir()) == []
    assert len(result.records) == 5  # stdout, as with mavlink: alone
    assert sum(m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "obs_seen"
               for m in receiver.drain()) == 5

