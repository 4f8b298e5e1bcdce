"""What every source shares: frame selection (`--start`, `--stride`, `--max-frames`)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol

from aerovis.frame import Frame


@dataclass(frozen=True, slots=True)
class FrameSelection:
    """Which frames of each source are processed: from `start`, every `stride`-th, at most
    `max_frames` of them. Indices keep counting the skipped frames."""

    start: int = 0
    stride: int = 1
    max_frames: int | None = None

    def wants(self, index: int) -> bool:
        """Whether frame `index` of a source is one to process."""
        return index >= self.start and (index - self.start) % self.stride == 0

    def count(self, available: int) -> int:
        """How many frames are processed from a source of `available` frames."""
        if available <= self.start:
            return 0
        chosen = (available - self.start + self.stride - 1) // self.stride
        return chosen if self.max_frames is None else min(chosen, self.max_frames)

    def done(self, emitted: int) -> bool:
        """Whether `emitted` frames already reach `max_frames`."""
        return self.max_frames is not None and emitted >= self.max_frames


class Source(Protocol):
    """A named, iterable stream of frames.

    Iterating may raise `InputError` after some frames were yielded (a truncated video, an
    undecodable image): the frames before it stay valid.
    """

    name: str

    def expected_frames(self) -> int | None:
        """Frames this source will yield with its selection, if known in advance."""
        ...

    def __iter__(self) -> Iterator[Frame]:
        ...
