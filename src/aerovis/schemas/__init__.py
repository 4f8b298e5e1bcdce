"""Checked-in JSON Schemas of aerovis's output."""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

FRAME_RECORD_V1 = "frame-record.v1.json"
EVENT_RECORD_V1 = "event-record.v1.json"


def load_schema(name: str = FRAME_RECORD_V1) -> dict[str, Any]:
    """A schema shipped in this package, parsed."""
    return json.loads(resources.files(__name__).joinpath(name).read_text(encoding="utf-8"))


def schema_for(record: dict[str, Any]) -> dict[str, Any]:
    """The schema a JSON line follows: event records carry `event`, frame records do not."""
    return load_schema(EVENT_RECORD_V1 if "event" in record else FRAME_RECORD_V1)
