"""JSON-lines output: one record per line, written whole and flushed, so a reader (or an
interrupted run) only ever sees complete lines."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TextIO

from aerovis.errors import UsageError


def encode_record(record: dict[str, Any]) -> str:
    """One record as a single JSON line (NaN refused: the output must be valid JSON)."""
    return json.dumps(record, ensure_ascii=False, allow_nan=False) + "\n"


class JsonlSink:
    """Writes records to a text stream, flushing after every line."""

    def __init__(self, stream: TextIO, owned: bool = False) -> None:
        self._stream = stream
        self._owned = owned

    @classmethod
    def to_file(cls, path: Path) -> JsonlSink:
        """A sink writing (truncating) `path`."""
        try:
            stream = path.open("w", encoding="utf-8", newline="\n")
        except OSError as exc:
            raise UsageError(
                f"cannot write output file {path}: {exc.strerror}",
                "check that its folder exists and is writable",
            ) from None
        return cls(stream, owned=True)

    def write(self, record: dict[str, Any]) -> None:
        self._stream.write(encode_record(record))
        self._stream.flush()

    def close(self) -> None:
        if self._owned:
            self._stream.close()
