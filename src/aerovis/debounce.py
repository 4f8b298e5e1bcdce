"""Hysteresis for conditions that flicker: a state changes only after the opposite condition
has held long enough, counted in processed frames and in the frames' seconds."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Dwell:
    """How long a condition must hold: `frames` processed frames and `seconds` of frame time
    (either may be None: not required). A dwell with neither holds at once."""

    frames: int | None = None
    seconds: float | None = None

    def met(self, frames: int, seconds: float | None) -> bool:
        if self.frames is not None and frames < self.frames:
            return False
        # 1 us of slack: frame times are rounded fractions (123/30 - 108/30 < 0.5 in floats)
        return self.seconds is None or (seconds is not None and seconds >= self.seconds - 1e-6)


class Debounce:
    """A boolean state that rises after its condition held for `rise` and falls after the
    condition failed for `fall`; `update` says when it changed."""

    def __init__(self, rise: Dwell, fall: Dwell) -> None:
        self.rise, self.fall = rise, fall
        self.state = False
        self._count = 0
        self._since: float | None = None

    def update(self, condition: bool, t: float | None) -> bool | None:
        """Feed one frame's condition; the new state if it changed on this frame, else None."""
        if condition == self.state:
            self._count, self._since = 0, None
            return None
        if self._count == 0:
            self._since = t
        self._count += 1
        elapsed = None if t is None or self._since is None else t - self._since
        dwell = self.fall if self.state else self.rise
        if not dwell.met(self._count, elapsed):
            return None
        self.state = condition
        self._count, self._since = 0, None
        return self.state
