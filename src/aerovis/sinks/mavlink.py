"""MAVLink out: what the pipeline saw, as messages a flight controller or its scripts read.

aerovis acts as an onboard-computer component (MAV_COMP_ID_ONBOARD_COMPUTER): it sends a
HEARTBEAT every second from its own thread; per frame, for the detection of the target label
(`--mavlink-target`; the track it followed last, else the largest), LANDING_TARGET with the
angles from the optical axis in MAV_FRAME_BODY_FRD (what ArduPilot's precision landing reads
with PLND_TYPE=1), and NAMED_VALUE_FLOAT `obs_seen` (1/0), `obs_x`, `obs_y` (offsets -1..1,
seed 000's x and y), `ttc_s` and `obs_dist` when known; and a STATUSTEXT for every event.
pymavlink is the optional extra `aerovis[mavlink]`; MAVLink 2 framing.
"""

from __future__ import annotations

import math
import os
import re
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aerovis.errors import OutputError, UsageError

PREFIX = "mavlink:"
INSTALL_HINT = "pip install 'aerovis[mavlink]'"
#: Severity of STATUSTEXT per event (MAV_SEVERITY: 4 warning, 5 notice, 6 info).
_SEVERITY = {"approach": 4, "inside": 5}
_STATUSTEXT_CHARS = 50
_ADDRESS = re.compile(r"^(udpout|udpin|udp|udpbcast|tcp|tcpin):(?P<host>[^:]*):(?P<port>\d+)$")
_SERIAL = re.compile(r"^(?P<device>(/|COM)[^,]*)(,(?P<baud>\d+))?$")


def is_mavlink(out: str) -> bool:
    """Whether an `--out` value asks for MAVLink."""
    return out.startswith(PREFIX)


def check_connection_string(text: str) -> str:
    """The pymavlink connection string of `mavlink:...`, refused with the forms it takes when
    malformed, its host does not resolve, or its serial device does not exist."""
    body = text.removeprefix(PREFIX)
    forms = ("write mavlink:udpout:HOST:PORT, mavlink:tcp:HOST:PORT or "
             "mavlink:/dev/ttyUSB0,57600")
    address = _ADDRESS.match(body)
    if address:
        port = int(address["port"])
        host = address["host"] or "0.0.0.0"
        if not 1 <= port <= 65535:
            raise UsageError(f"--out {text!r}: port {port} is not 1..65535", forms)
        try:
            socket.getaddrinfo(host, port)
        except socket.gaierror:
            raise UsageError(f"--out {text!r}: host {host!r} does not resolve",
                             "give a literal address or a resolvable name") from None
        return body
    serial = _SERIAL.match(body)
    if serial:
        device = serial["device"]
        if device.startswith("/") and not Path(device).exists():
            raise OutputError(f"--out {text!r}: serial device {device} does not exist",
                              "check the cable and the name (ls /dev/tty*)")
        return body
    raise UsageError(f"malformed MAVLink address --out {text!r}", forms)


def _import_mavutil() -> Any:
    """pymavlink's mavutil, speaking MAVLink 2 (LANDING_TARGET's extension fields need it)."""
    os.environ["MAVLINK20"] = "1"
    try:
        from pymavlink import mavutil
    except ImportError:
        raise UsageError("MAVLink output needs pymavlink, which is not installed",
                         INSTALL_HINT) from None
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # imported before the variable was set
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


class MavlinkSink:
    """Sends frame and event records as MAVLink messages over one pymavlink connection."""

    def __init__(self, target: str, label: str | None, warn: Callable[[str], None],
                 system_id: int = 1) -> None:
        connection = check_connection_string(target)
        mavutil = _import_mavutil()
        self._mav_module = mavutil.mavlink
        baud = 57600
        if _SERIAL.match(connection) and "," in connection:
            connection, baud_text = connection.rsplit(",", 1)
            baud = int(baud_text)
        try:
            self._link = mavutil.mavlink_connection(
                connection, baud=baud, source_system=system_id,
                source_component=mavutil.mavlink.MAV_COMP_ID_ONBOARD_COMPUTER, retries=0,
                input=False)
        except (OSError, ImportError) as exc:
            if isinstance(exc, ImportError):
                raise UsageError("MAVLink over a serial port needs pyserial",
                                 INSTALL_HINT) from None
            raise OutputError(f"cannot open MAVLink --out {target!r}: {exc}",
                              "check the address and that the other end is there") from None
        self.target = target
        self.label = label
        self._warn = warn
        self._lock = threading.Lock()
        self._started = time.monotonic()
        self._followed: int | None = None
        self._failures = 0
        self._stop = threading.Event()
        self._heart = threading.Thread(target=self._beat, name="mavlink-heartbeat", daemon=True)
        self._heart.start()

    # ---------------------------------------------------------------- sending

    def _send(self, build: Callable[[Any], None]) -> None:
        with self._lock:
            try:
                build(self._link.mav)
            except OSError as exc:  # e.g. no route, peer gone; the other sinks go on
                self._failures += 1
                if self._failures == 1:
                    self._warn(f"sending MAVLink to {self.target} failed: {exc}")

    def _beat(self) -> None:
        m = self._mav_module
        while True:
            self._send(lambda mav: mav.heartbeat_send(
                m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0,
                m.MAV_STATE_ACTIVE))
            if self._stop.wait(1.0):
                return

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self._started) * 1000)

    def _value(self, name: str, value: float) -> None:
        self._send(lambda mav: mav.named_value_float_send(self._boot_ms(), name.encode(),
                                                          float(value)))

    # ---------------------------------------------------------------- records

    def write(self, record: dict[str, Any]) -> None:
        if "event" in record:
            self._status(record)
        elif self.label is not None:
            self._target(record)

    def _pick(self, record: dict[str, Any]) -> dict[str, Any] | None:
        """The target detection: the track followed so far if still seen, else the largest."""
        candidates = [d for d in record["detections"] if d["label"] == self.label]
        if not candidates:
            return None
        same = [d for d in candidates
                if self._followed is not None and d.get("track_id") == self._followed]
        chosen = same[0] if same else max(candidates, key=lambda d: d["area_px"])
        self._followed = chosen.get("track_id")
        return chosen

    def _target(self, record: dict[str, Any]) -> None:
        detection = self._pick(record)
        self._value("obs_seen", 1.0 if detection else 0.0)
        if detection is None:
            return
        angle, size = detection.get("angle_deg"), detection.get("size_deg")
        distance = detection.get("distance_m")
        if angle is not None:
            m = self._mav_module
            size_rad = [math.radians(v) for v in size] if size else [0.0, 0.0]
            self._send(lambda mav: mav.landing_target_send(
                int((time.monotonic() - self._started) * 1e6), 0, m.MAV_FRAME_BODY_FRD,
                math.radians(angle[0]), math.radians(angle[1]),
                float(distance) if distance is not None else 0.0, size_rad[0], size_rad[1],
                type=m.LANDING_TARGET_TYPE_VISION_OTHER, position_valid=0))
        offset = detection.get("offset")
        if offset is not None:
            self._value("obs_x", offset[0])
            self._value("obs_y", offset[1])
        if detection.get("ttc_s") is not None:
            self._value("ttc_s", detection["ttc_s"])
        if distance is not None:
            self._value("obs_dist", distance)

    def _status(self, record: dict[str, Any]) -> None:
        parts = [f"aerovis {record['event']}"]
        if record.get("track_id") is not None:
            parts.append(f"id {record['track_id']}")
        if record.get("label"):
            parts.append(str(record["label"]))
        if record.get("ttc_s") is not None:
            parts.append(f"ttc {record['ttc_s']:.1f}s")
        if "value" in record:
            parts.append("on" if record["value"] else "off")
        text = " ".join(parts)[:_STATUSTEXT_CHARS]
        severity = _SEVERITY.get(str(record["event"]), 6)
        self._send(lambda mav: mav.statustext_send(severity, text.encode()))

    def close(self) -> None:
        self._stop.set()
        self._heart.join(timeout=2.0)
        with self._lock:
            self._link.close()
