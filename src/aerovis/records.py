"""Reading saved JSON lines back (`aerovis annotate`, `aerovis report`).

Frame records are the lines with `source`, `frame` and `detections`; event records (an
`event` key) share the file and are skipped here. A line that is not JSON, or not a record,
is refused with its line number: a truncated or foreign file is better named than drawn.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from aerovis.errors import InputError

Record = dict[str, Any]


def is_frame_record(value: Any) -> bool:
    """Whether a parsed line is a frame record (not an event, not something else)."""
    return (isinstance(value, dict) and "event" not in value
            and isinstance(value.get("source"), str) and isinstance(value.get("frame"), int)
            and isinstance(value.get("detections"), list))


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
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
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
            records.append(value)
        else:
            raise InputError(f"{path}:{number}: not an aerovis frame record (needs source, "
                             "frame and detections)", "give the file `aerovis detect` wrote")
    if not records:
        what = f"only {events} event record(s)" if events else "no records"
        raise InputError(f"{path} has {what}: nothing to draw or report",
                         "run `aerovis detect INPUT --out FILE` and give that FILE")
    return records
