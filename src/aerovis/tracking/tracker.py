"""Tracks of one label across the frames of one source.

A detection no track claims starts a tentative track; `min_hits` consecutive matches confirm
it and give it the next id. A confirmed track that is not matched coasts on its predicted
motion until it has been unseen for `max_age_frames` source frames (or `max_age_s` seconds),
so an object hidden for a few frames comes back with its id. A tentative track that misses
once is dropped. Time comes from the frames (`t`, else the frame index at a nominal rate),
never from the wall clock, so frames dropped on a live stream only lengthen one step.
"""

from __future__ import annotations

from dataclasses import dataclass

from aerovis.tracking.assign import Box, assign
from aerovis.tracking.kalman import BoxKalman

#: Frame rate assumed to turn frame indices into time when frames carry no `t`.
NOMINAL_FPS = 30.0


@dataclass(frozen=True, slots=True)
class TrackerSettings:
    min_hits: int
    max_age_frames: int
    max_age_s: float | None
    min_iou: float
    max_distance_diag: float


@dataclass(slots=True)
class Track:
    """One object's filter and bookkeeping."""

    kalman: BoxKalman
    first_index: int
    last_index: int
    last_time_s: float
    hits: int = 1
    track_id: int | None = None

    @property
    def confirmed(self) -> bool:
        return self.track_id is not None


@dataclass(frozen=True, slots=True)
class Match:
    """What the tracker says about one detection of the frame."""

    track_id: int | None
    age_frames: int
    velocity_px_s: tuple[float, float]


class Tracker:
    """Multi-object tracker of one label (ids are given by the caller's counter)."""

    def __init__(self, settings: TrackerSettings, next_id: list[int]) -> None:
        self.settings = settings
        self.tracks: list[Track] = []
        self._next_id = next_id
        self._time_s: float | None = None

    def step(self, index: int, time_s: float, boxes: list[Box]) -> list[Match]:
        """Advance to frame `index` at `time_s` and match its `boxes`; one Match per box."""
        dt = 0.0 if self._time_s is None else time_s - self._time_s
        self._time_s = time_s
        for track in self.tracks:
            track.kalman.predict(dt)
        by_box = self._associate(boxes, index, time_s)
        survivors = []
        for track in self.tracks:
            if track.last_index == index or self._keeps(track, index, time_s):
                survivors.append(track)
        self.tracks = survivors
        for bi, box in enumerate(boxes):
            if bi not in by_box:
                track = Track(BoxKalman(box), index, index, time_s)
                self.tracks.append(track)
                by_box[bi] = track
        s = self.settings
        matches = []
        for bi in range(len(boxes)):
            track = by_box[bi]
            if track.track_id is None and track.hits >= s.min_hits:
                track.track_id = self._next_id[0]
                self._next_id[0] += 1
            matches.append(Match(track.track_id, index - track.first_index + 1,
                                 track.kalman.velocity()))
        return matches

    def _associate(self, boxes: list[Box], index: int, time_s: float) -> dict[int, Track]:
        """Match confirmed tracks first, then tentative ones to the boxes left over, so a
        spurious new track cannot take an established object's detection."""
        s = self.settings
        by_box: dict[int, Track] = {}
        for confirmed in (True, False):
            tracks = [t for t in self.tracks if t.confirmed == confirmed]
            free = [bi for bi in range(len(boxes)) if bi not in by_box]
            pairs = assign([t.kalman.box() for t in tracks], [boxes[bi] for bi in free],
                           s.min_iou, s.max_distance_diag)
            for ti, fi in pairs:
                track, bi = tracks[ti], free[fi]
                track.kalman.update(boxes[bi])
                track.hits += 1
                track.last_index, track.last_time_s = index, time_s
                by_box[bi] = track
        return by_box

    def _keeps(self, track: Track, index: int, time_s: float) -> bool:
        """Whether an unmatched track lives on: confirmed and not unseen for too long."""
        if not track.confirmed:
            return False
        s = self.settings
        if index - track.last_index > s.max_age_frames:
            return False
        return s.max_age_s is None or time_s - track.last_time_s <= s.max_age_s
