"""Per-frame camera-to-wall distance: a constant (`--distance`) or a sensor log
(`--distance-log`, CSV or JSON lines keyed by `t` seconds or `frame`, giving `distance_m`).

A frame between two log entries gets the linear interpolation of them; a frame farther than
`tolerance` from every entry gets no distance (its metric fields are null, never a guess).
"""

from __future__ import annotations

import bisect
import csv
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from aerovis.errors import UsageError
from aerovis.frame import Frame

DistanceOf = Callable[[Frame], "float | None"]

#: The farthest wall aerovis measures, m: a bound that keeps every metric field finite.
MAX_DISTANCE_M = 100_000.0


def plausible_distance(distance_m: float) -> bool:
    """Positive, finite and at most MAX_DISTANCE_M metres."""
    return math.isfinite(distance_m) and 0 < distance_m <= MAX_DISTANCE_M


def constant_distance(distance_m: float) -> DistanceOf:
    """Every frame at the same distance."""
    if not plausible_distance(distance_m):
        raise UsageError(f"--distance must be a positive number of metres up to "
                         f"{MAX_DISTANCE_M:.0f}, got {distance_m}")
    return lambda frame: distance_m


@dataclass(frozen=True)
class DistanceLog:
    """Sorted (key, distance) samples; `key` is "t" (seconds) or "frame" (index)."""

    key: str
    keys: list[float]
    distances: list[float]
    tolerance: float

    def __call__(self, frame: Frame) -> float | None:
        value = frame.t if self.key == "t" else float(frame.index)
        return None if value is None else self.at(value)

    def at(self, value: float) -> float | None:
        """Distance at `value` of the key, interpolated, or None if no entry is near."""
        i = bisect.bisect_left(self.keys, value)
        before = i - 1 if i > 0 else None
        after = i if i < len(self.keys) else None
        if after is not None and self.keys[after] == value:
            return self.distances[after]
        near_before = before is not None and value - self.keys[before] <= self.tolerance
        near_after = after is not None and self.keys[after] - value <= self.tolerance
        if near_before and near_after:
            k0, k1 = self.keys[before], self.keys[after]  # type: ignore[index]
            d0, d1 = self.distances[before], self.distances[after]  # type: ignore[index]
            return d0 + (d1 - d0) * (value - k0) / (k1 - k0)
        if near_before:
            return self.distances[before]  # type: ignore[index]
        if near_after:
            return self.distances[after]  # type: ignore[index]
        return None


def load_distance_log(path: Path, tolerance: float | None = None) -> DistanceLog:
    """Read a CSV (with a header) or JSON-lines distance log."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise UsageError(f"distance log not found: {path}", "check the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"cannot read distance log {path}: {exc}") from None
    rows = _json_rows(text, path) if text.lstrip().startswith("{") else _csv_rows(text)
    if not rows:
        raise UsageError(f"distance log {path} has no entries",
                         "it needs rows with `t` or `frame` and `distance_m`")
    key = "t" if "t" in rows[0] else "frame"
    samples: list[tuple[float, float]] = []
    for number, row in enumerate(rows, start=1):
        try:
            k, d = float(row[key]), float(row["distance_m"])
        except (KeyError, TypeError, ValueError):
            raise UsageError(
                f"distance log {path}, entry {number}: needs a number `{key}` and `distance_m`",
                f"got {row}",
            ) from None
        if not (math.isfinite(k) and plausible_distance(d)):
            raise UsageError(f"distance log {path}, entry {number}: distance_m must be > 0 "
                             f"and at most {MAX_DISTANCE_M:.0f}, and `{key}` finite")
        samples.append((k, d))
    samples.sort()
    default_tolerance = 0.5 if key == "t" else 15.0
    return DistanceLog(key=key, keys=[k for k, _ in samples], distances=[d for _, d in samples],
                       tolerance=default_tolerance if tolerance is None else tolerance)


def _csv_rows(text: str) -> list[dict[str, str]]:
    """Rows keyed by the header; surplus fields (DictReader's None key) are dropped."""
    reader = csv.DictReader(line for line in text.splitlines() if line.strip())
    return [{k.strip(): (v or "").strip() for k, v in row.items() if isinstance(k, str)}
            for row in reader]


def _json_rows(text: str, path: Path) -> list[dict[str, object]]:
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise UsageError(f"distance log {path}, line {number}: invalid JSON ({exc.msg})") \
                from None
        except RecursionError:
            raise UsageError(f"distance log {path}, line {number}: JSON nested too deep, "
                             "expected an object") from None
        if not isinstance(row, dict):
            raise UsageError(f"distance log {path}, line {number}: expected an object")
        rows.append(row)
    return rows
