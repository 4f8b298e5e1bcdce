"""`--events-only`: pass event records to a sink, drop frame records."""

from __future__ import annotations

from typing import Any

from aerovis.run import Sink


class EventsOnly:
    """Wraps a sink so that it only receives records with an `event` key."""

    def __init__(self, sink: Sink) -> None:
        self._sink = sink

    def write(self, record: dict[str, Any]) -> None:
        if "event" in record:
            self._sink.write(record)

    def close(self) -> None:
        close = getattr(self._sink, "close", None)
        if close is not None:
            close()
