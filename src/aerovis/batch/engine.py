"""What the driver expects of an engine: take tasks, report progress and outcomes, stop."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from aerovis.batch.tasks import Task, TaskOutcome


@dataclass(frozen=True)
class Report:
    """A running task's news: `total` (frames it expects, -1 unknown) or `frames` (so far)."""

    task_id: int
    kind: str
    value: int


Event = Report | TaskOutcome


class Engine(Protocol):
    """Runs tasks somewhere; the driver polls it for events until it is idle."""

    def submit(self, task: Task) -> None:
        """Queue a task; it runs when a worker is free (dispatched by the next `poll` at the
        latest)."""

    def poll(self, timeout_s: float) -> list[Event]:
        """Events since the last poll, waiting up to `timeout_s` for the first."""

    def busy(self) -> bool:
        """Whether any task is queued or running."""

    def stop(self) -> None:
        """Start no queued task; ask running ones to stop after their frame in hand."""

    def close(self) -> None:
        """Release the workers (kill those still running)."""
