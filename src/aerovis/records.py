"""Reading saved JSON lines back (`aerovis annotate`, `aerovis report`).

Frame records are the lines with `source`, `frame` and `detections`; event records (an
`event` key) share the file and are skipped here. A line that is not JSON, or not a record,
is refused with its line number: a truncated or foreign file is better named than drawn.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from aerovis.errors import InputError, not_utf8
from aerovis.evaluation.records import RecordsError, record_from

Record = dict[str, Any]


def is_frame_record(value: Any) -> bool:
    """Whether a parsed line is a frame record (not an event, not something else)."""
    return (isinstance(value, dict) and "event" not in value
            and isinstance(value.get("source"), str) and isinstance(value.get("frame"), int)
            and isinstance(value.get("detections"), list))


def _check_record(value: Record, where: str) -> None:
    """Refuse a record whose detections are malformed (what `aerovis eval` refuses too) or
    whose confidence is not a finite number (a detector's score: hog_detect's SVM margin
    goes above 1). A frame repeated is drawn as often as it comes: `detect a.png a.png`
    writes it twice."""
    try:
        record_from(value, where, 0)
    except RecordsError as exc:
        raise InputError(exc.message, "give the file `aerovis detect` wrote") from None
    for index, detection in enumerate(value["detections"]):
        confidence = detection.get("confidence")
        if confidence is not None and not (isinstance(confidence, int | float)
                                           and not isinstance(confidence, bool)
                                           and math.isfinite(confidence)):
            raise InputError(f"{where}: detections[{index}]: `confidence` must be a number "
                             f"or null (got {confidence!r})",
                             "give the file `aerovis detect` wrote")


def load_frame_records(path: Path) -> list[Record]:
    """The frame records of a JSON-lines file, in file order; InputError (exit 3) if the
    file cannot be read, holds a broken line, or has no frame record at all."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"no such detections file: {path}", "check the path") from None
    except IsADirectoryError:
        raise InputError(f"{path} is a folder, not a detections file",
                         "give the JSON-lines file `aerovis detect --out` wrote") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"cannot read detections file {path}: {not_utf8(exc)}",
                         "give the JSON-lines file `aerovis detect --out` wrote") from None
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise InputError(f"cannot read detections file {path}: {reason}",
                         "give the JSON-lines file `aerovis detect --out` wrote") from None
    records: list[Record] = []
    events = 0
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            value = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}:{number}: not a JSON line ({exc.msg})",
                             "the file is cut off or not aerovis output; re-run detect") from None
        except RecursionError:
            raise InputError(f"{path}:{number}: not an aerovis frame record (JSON nested too "
                             "deep to read)", "give the file `aerovis detect` wrote") from None
        if isinstance(value, dict) and "event" in value:
            events += 1
        elif is_frame_record(value):
            _check_record(value, f"{path}:{number}")
            records.append(value)
        else:
            raise InputError(f"{path}:{number}: not an aerovis frame record (needs source, "
                             "frame and detections)", "give the file `aerovis detect` wrote")
    if not records:
        what = f"only {events} event record(s)" if events else "no records"
        raise InputError(f"{path} has {what}: nothing to draw or report",
                         "run `aerovis detect INPUT --out FILE` and give that FILE")
    return records
