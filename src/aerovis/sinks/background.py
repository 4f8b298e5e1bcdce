"""A worker thread that draws and encodes frames beside the detect loop.

On two cores, drawing, colour conversion and H.264 encoding overlap the stages instead of
adding to them (OpenCV and FFmpeg release the GIL). Two hand-over policies:

- `wait`: a bounded queue; when it is full the detect loop waits (a file must get every
  frame, and the bound keeps memory flat);
- `latest`: one slot; a frame still waiting when the next arrives is dropped and counted
  (a live stream must never slow detection, and an old frame is worth nothing to a pilot).

An error on the worker (a full disk) is raised in the detect loop at the next hand-over or
at `close()`, so it ends the run with its own message.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Generic, Literal, TypeVar

T = TypeVar("T")
HandOver = Literal["wait", "latest"]


class BackgroundWorker(Generic[T]):
    """Runs `handle(item)` for submitted items on one thread, in order."""

    def __init__(self, handle: Callable[[T], None], policy: HandOver, depth: int = 6,
                 name: str = "aerovis-sink") -> None:
        self._handle = handle
        self._capacity = 1 if policy == "latest" else depth
        self._policy = policy
        self._items: deque[T] = deque()
        self._cond = threading.Condition()
        self._closing = False
        self._failure: BaseException | None = None
        self._reported = False
        self.dropped = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, item: T) -> None:
        """Queue `item`; wait for room (`wait`) or replace the waiting one (`latest`)."""
        with self._cond:
            self._raise_failure()
            if self._policy == "latest":
                if self._items:
                    self._items.popleft()
                    self.dropped += 1
            else:
                while len(self._items) >= self._capacity and self._failure is None:
                    self._cond.wait()
                if self._failure is not None:
                    self._reported = False  # the loop has not seen it yet if it came now
                    self._raise_failure()
            self._items.append(item)
            self._cond.notify_all()

    def close(self) -> None:
        """Handle what is queued, stop the thread, and raise its error if it had one."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join()
        with self._cond:
            self._raise_failure()

    def _raise_failure(self) -> None:
        if self._failure is not None and not self._reported:
            self._reported = True
            raise self._failure

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._items and not self._closing:
                    self._cond.wait()
                if not self._items:
                    return
                item = self._items.popleft()
                self._cond.notify_all()
            try:
                self._handle(item)
            except BaseException as exc:  # handed to the detect loop, which reports it
                with self._cond:
                    self._failure = exc
                    self._items.clear()
                    self._cond.notify_all()
                return
