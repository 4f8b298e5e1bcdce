"""Read frame records (aerovis output, or truth in the same format) from JSON lines.

Only what scoring needs is checked: `source`, `frame`, and per detection `label`, `bbox` and,
where present, `center` and `area_m2`. Other keys (`t`, `radius_px`, `proceed`, ...) are kept
out of the way, and event records (with an `event` key) share the stream and are skipped.
A malformed line is refused with its file and line number.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aerovis.errors import InputError, UsageError, not_utf8


class RecordsError(UsageError):
    """A detections or truth file is not valid frame records (exit 2)."""


@dataclass(frozen=True, slots=True)
class Box:
    """One detection or truth object as scoring sees it."""

    label: str
    bbox: tuple[int, int, int, int]
    center: tuple[float, float]
    area_m2: float | None = None


@dataclass(frozen=True, slots=True)
class Record:
    """One frame's boxes, and where it is in its file (for error messages)."""

    source: str
    frame: int
    boxes: tuple[Box, ...]
    line: int


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _box(raw: Any, where: str) -> Box:
    if not isinstance(raw, dict):
        raise RecordsError(f"{where}: a detection must be an object with `label` and `bbox`")
    label = raw.get("label")
    if not isinstance(label, str) or not label:
        raise RecordsError(f"{where}: `label` must be non-empty text (got {label!r})")
    bbox = raw.get("bbox")
    if (not isinstance(bbox, list) or len(bbox) != 4
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in bbox)
            or min(bbox) < 0 or min(bbox[2:]) < 1):
        raise RecordsError(f"{where}: `bbox` must be [x, y, w, h] in whole pixels, x and y "
                           f">= 0, w and h >= 1 (got {bbox!r})")
    x, y, w, h = bbox
    center = raw.get("center")
    if center is None:
        center = [x + w / 2.0, y + h / 2.0]
    if not isinstance(center, list) or len(center) != 2 or not all(map(_number, center)):
        raise RecordsError(f"{where}: `center` must be [x, y] in pixels (got {center!r})")
    area = raw.get("area_m2")
    if area is not None and not (_number(area) and area >= 0):
        raise RecordsError(f"{where}: `area_m2` must be a number >= 0 or null (got {area!r})")
    return Box(label, (x, y, w, h), (float(center[0]), float(center[1])),
               None if area is None else float(area))


def parse_record(text: str, where: str, line: int) -> Record | None:
    """One JSON line as a record; None for an event record. `where` is `file:line`."""
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RecordsError(f"{where}: not JSON ({exc.msg}, column {exc.colno})",
                           "each line must be one frame record") from None
    except RecursionError:
        raise RecordsError(f"{where}: not a frame record (JSON nested too deep to read)",
                           "each line must be one frame record") from None
    if not isinstance(raw, dict):
        raise RecordsError(f"{where}: a frame record must be a JSON object")
    if "event" in raw:
        return None
    return record_from(raw, where, line)


def record_from(raw: dict[str, Any], where: str, line: int) -> Record:
    """A parsed frame record checked field by field (RecordsError names what is wrong)."""
    source, frame, detections = raw.get("source"), raw.get("frame"), raw.get("detections")
    if not isinstance(source, str) or not source:
        raise RecordsError(f"{where}: `source` must be non-empty text (got {source!r})")
    if not isinstance(frame, int) or isinstance(frame, bool) or frame < 0:
        raise RecordsError(f"{where}: `frame` must be a whole number >= 0 (got {frame!r})")
    if not isinstance(detections, list):
        raise RecordsError(f"{where}: `detections` must be a list (got {detections!r})",
                           "write `\"detections\": []` for a frame with nothing in it")
    boxes = tuple(_box(d, f"{where}: detections[{i}]") for i, d in enumerate(detections))
    return Record(source, frame, boxes, line)


def read_records(path: Path, role: str) -> list[Record]:
    """Every frame record of a JSON-lines file; `role` (detections, truth) names it in errors.

    Raises InputError (exit 3) when the file cannot be read, RecordsError (exit 2) when a line
    is malformed or a source's frame appears twice. `-` reads standard input."""
    try:
        text = (sys.stdin.read() if str(path) == "-"
                else path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise InputError(f"{role} file not found: {path}", "check the path") from None
    except IsADirectoryError:
        raise InputError(f"{role} file {path} is a folder", "give a .jsonl file") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"cannot read {role} file {path}: {not_utf8(exc)}",
                         "give JSON lines in UTF-8 (e.g. iconv -f latin1 -t utf-8)") from None
    except OSError as exc:
        raise InputError(f"cannot read {role} file {path}: {exc.strerror or exc}") from None
    records: list[Record] = []
    seen: dict[tuple[str, int], int] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        record = parse_record(line, f"{path}:{number}", number)
        if record is None:
            continue
        key = (record.source, record.frame)
        if key in seen:
            raise RecordsError(f"{path}:{number}: frame {record.frame} of {record.source} "
                               f"appears twice (first on line {seen[key]})",
                               "give one record per frame")
        seen[key] = number
        records.append(record)
    if not records:
        raise RecordsError(f"{role} file {path} has no frame records",
                           "write one JSON line per frame: source, frame, detections")
    return records
