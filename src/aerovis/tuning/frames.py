"""Frames for repeated pipeline runs, held in memory only up to a cap.

`tune` runs the pipeline over the same frames once per candidate. Decoded frames are kept in
memory in their order until the next one would pass `cap_bytes` (1280x720 BGR is 2.6 MiB a
frame); the frames after that are decoded again on every pass, so memory stays bounded
however long the input is, at the cost of decoding time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

from aerovis.frame import Frame
from aerovis.sources.base import Source

MIB = 1024 * 1024


class FrameStore:
    """Every selected frame of the sources, as (source ordinal, frame), pass after pass."""

    def __init__(self, open_sources: Callable[[], Sequence[Source]], cap_bytes: int) -> None:
        self._open = open_sources
        self.cap_bytes = cap_bytes
        self._cached: list[tuple[int, Frame]] = []
        self._cached_bytes = 0
        self._complete = False
        self._seen_once = False
        self.total_frames = 0

    @property
    def cached_frames(self) -> int:
        return len(self._cached)

    @property
    def cached_bytes(self) -> int:
        return self._cached_bytes

    def _decoded(self) -> Iterator[tuple[int, Frame]]:
        for ordinal, source in enumerate(self._open()):
            for frame in source:
                yield ordinal, frame

    def frames(self) -> Iterator[tuple[int, Frame]]:
        """One pass over every frame, in order."""
        if self._seen_once:
            yield from self._cached
            if not self._complete:
                for position, item in enumerate(self._decoded()):
                    if position >= len(self._cached):
                        yield item
            return
        caching = True
        count = 0
        for item in self._decoded():
            count += 1
            size = item[1].image.nbytes
            if caching and self._cached_bytes + size <= self.cap_bytes:
                self._cached.append(item)
                self._cached_bytes += size
            else:
                caching = False
            yield item
        self.total_frames = count
        self._complete = caching
        self._seen_once = True
