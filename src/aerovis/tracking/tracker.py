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

#: A detected edge this close to the frame border is the border, not the object's edge.
BORDER_PX = 1.0
#: How much (share of the length, + 2.5 px: blob edges jitter by a pixel) one edge may move
#: against the other before the box is taken to be partly hidden or merged.
EDGE_TOLERANCE = 0.03
#: ... and only when one edge agrees: its offset at most this share of the other's (both
#: edges moving apart or together is the object growing or shrinking).
ONE_SIDED = 0.35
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
    #: Width and height when last seen whole (not clipped, hidden or merged).
    lengths: list[float]
    hits: int = 1
    track_id: int | None = None

    @property
    def confirmed(self) -> bool:
        return self.track_id is not None


@dataclass(slots=True)
class Match:
    """What the tracker says about one detection of the frame."""

    track_id: int | None
    age_frames: int
    velocity_px_s: tuple[float, float]


def measurement(predicted: Box, detected: Box, lengths: list[float],
                frame_size: tuple[int, int], confirmed: bool) -> tuple[Box, bool]:
    """The box to feed the filter, axis by axis, so that a partly hidden object neither
    shrinks nor drags its track, and whether it had to be corrected:

    - an edge on the frame border is not the object's: the inner edge is, and the object is
      at least as long as last seen whole;
    - for a confirmed track, when one detected edge agrees with its prediction and the other
      does not (it stopped at an occluder, or the blob merged with a neighbour), the agreeing
      edge is trusted, with the length last seen whole;
    - otherwise the detection is taken as it is, and `lengths` (the lengths last seen whole)
      are updated.
    """
    centre, size = [detected[0], detected[1]], [detected[2], detected[3]]
    corrected = False
    for axis in (0, 1):
        length_p, length_d = predicted[2 + axis], detected[2 + axis]
        low_p, high_p = predicted[axis] - length_p / 2, predicted[axis] + length_p / 2
        low_d, high_d = detected[axis] - length_d / 2, detected[axis] + length_d / 2
        at_low, at_high = low_d <= BORDER_PX, high_d >= frame_size[axis] - BORDER_PX
        if at_low != at_high:
            length = max(lengths[axis], length_d) if confirmed else length_d
            centre[axis] = high_d - length / 2 if at_low else low_d + length / 2
            size[axis] = length
            corrected = True
            continue
        off_low, off_high = abs(low_d - low_p), abs(high_d - high_p)
        if (at_low or not confirmed
                or not min(off_low, off_high) <= ONE_SIDED * max(off_low, off_high)
                or abs(off_low - off_high) <= EDGE_TOLERANCE * length_p + 2.5):
            lengths[axis] = length_d  # seen whole (or no one edge to trust)
            continue
        half = lengths[axis] / 2
        centre[axis] = low_d + half if off_low <= off_high else high_d - half
        size[axis] = lengths[axis]
        corrected = True
    return (centre[0], centre[1], size[0], size[1]), corrected


class Tracker:
    """Multi-object tracker of one label (ids are given by the caller's counter)."""

    def __init__(self, settings: TrackerSettings, next_id: list[int]) -> None:
        self.settings = settings
        self.tracks: list[Track] = []
        self._next_id = next_id
        self._time_s: float | None = None

    def step(self, index: int, time_s: float, boxes: list[Box],
             frame_size: tuple[int, int]) -> list[Match]:
        """Advance to frame `index` at `time_s` and match its `boxes` (in a frame of
        `frame_size`, width and height); one Match per box."""
        dt = 0.0 if self._time_s is None else time_s - self._time_s
        self._time_s = time_s
        predicted = [track.kalman.predict(dt) for track in self.tracks]
        by_box = self._associate(boxes, predicted, index, time_s, frame_size)
        survivors = []
        for track in self.tracks:
            if track.last_index == index or self._keeps(track, index, time_s):
                survivors.append(track)
        self.tracks = survivors
        for bi, box in enumerate(boxes):
            if bi not in by_box:
                track = Track(BoxKalman(box), index, index, time_s, [box[2], box[3]])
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

    def _associate(self, boxes: list[Box], predicted: list[Box], index: int, time_s: float,
                   frame_size: tuple[int, int]) -> dict[int, Track]:
        """Match confirmed tracks first, then tentative ones to the boxes left over, so a
        spurious new track cannot take an established object's detection. `predicted` are
        the tracks' predicted boxes, in the order of `self.tracks`."""
        s = self.settings
        by_box: dict[int, Track] = {}
        confirmed = [i for i, t in enumerate(self.tracks) if t.track_id is not None]
        tentative = [i for i, t in enumerate(self.tracks) if t.track_id is None]
        for group in (confirmed, tentative):
            if not group:
                continue
            free = ([bi for bi in range(len(boxes)) if bi not in by_box] if by_box
                    else list(range(len(boxes))))
            tracks = [self.tracks[i] for i in group]
            guesses = [predicted[i] for i in group]
            pairs = assign(guesses, [boxes[bi] for bi in free], s.min_iou,
                           s.max_distance_diag)
            for ti, fi in pairs:
                track, bi = tracks[ti], free[fi]
                box, corrected = measurement(guesses[ti], boxes[bi], track.lengths,
                                             frame_size, track.track_id is not None)
                track.kalman.update(box)
                if corrected:  # the size seen was not the object's: it did not change
                    track.kalman.hold_size()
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
