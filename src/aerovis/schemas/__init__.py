"""Checked-in JSON Schemas of aerovis's output."""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

FRAME_RECORD_V1 = "frame-record.v1.json"


def load_schema(name: str = FRAME_RECORD_V1) -> dict[str, Any]:
    """A schema shipped in this package, parsed."""
    return json.loads(resources.files(__name__).joinpath(name).read_text(encoding="utf-8"))
