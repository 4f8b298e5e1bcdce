"""Propose an HSV range that tells a marked object's pixels from the rest of the frame.

What users of seed 000 and PhotonVision do with six sliders, done by counting: every pixel
inside the ROI counts as the object's, every pixel outside as background, and the range (hue
possibly wrapping through 0, saturation and value intervals) that maximises the pixel F1 is
found by coordinate ascent over 3-D histograms with summed-area tables, so each candidate
range costs eight look-ups. The range is then widened, bound by bound, as long as the F1 stays
within `slack` of the best: a range fitted exactly to one picture would miss the same object
under slightly other light. Each bound moves at most a few levels past the fit, and a range
that picks hues keeps saturation and value above the levels where hue is noise.

A box around a round object holds background in its corners, which count as missed object
pixels: the pixel recall of a disc's tight box is at most pi/4 = 0.79.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from aerovis.tuning.roi import Roi

HUES = 180
#: Saturation and value are counted in bins of this many levels.
SV_STEP = 4
SV_BINS = 256 // SV_STEP


@dataclass(frozen=True, slots=True)
class HsvRange:
    """An inclusive OpenCV HSV range; lower hue above upper hue wraps through 0."""

    lower: tuple[int, int, int]
    upper: tuple[int, int, int]

    def as_lists(self) -> list[list[int]]:
        return [list(self.lower), list(self.upper)]


@dataclass(frozen=True, slots=True)
class MaskProposal:
    """The proposed range and how it separates the ROI from the rest of this image."""

    range: HsvRange
    precision: float
    recall: float
    f1: float


# Bins are (h0, h1, s0, s1, v0, v1), inclusive; h1 < h0 wraps.
Bounds = tuple[int, int, int, int, int, int]


class _Counts:
    """Summed-area table of a 3-D (H, S bins, V bins) histogram: any box in O(1)."""

    def __init__(self, hist: np.ndarray) -> None:
        table = np.zeros((HUES + 1, SV_BINS + 1, SV_BINS + 1), np.int64)
        table[1:, 1:, 1:] = hist.cumsum(0).cumsum(1).cumsum(2)
        self.table = table
        self.total = int(hist.sum())

    def _box(self, h0: int, h1: int, s0: int, s1: int, v0: int, v1: int) -> int:
        t = self.table
        h1, s1, v1 = h1 + 1, s1 + 1, v1 + 1
        return int(t[h1, s1, v1] - t[h0, s1, v1] - t[h1, s0, v1] - t[h1, s1, v0]
                   + t[h0, s0, v1] + t[h0, s1, v0] + t[h1, s0, v0] - t[h0, s0, v0])

    def count(self, b: Bounds) -> int:
        h0, h1, s0, s1, v0, v1 = b
        if s0 > s1 or v0 > v1:
            return 0
        if h0 <= h1:
            return self._box(h0, h1, s0, s1, v0, v1)
        return self._box(h0, HUES - 1, s0, s1, v0, v1) + self._box(0, h1, s0, s1, v0, v1)


def _histogram(hsv: np.ndarray) -> np.ndarray:
    h = hsv[..., 0].astype(np.int64).ravel()
    s = (hsv[..., 1] // SV_STEP).astype(np.int64).ravel()
    v = (hsv[..., 2] // SV_STEP).astype(np.int64).ravel()
    flat = np.bincount((h * SV_BINS + s) * SV_BINS + v, minlength=HUES * SV_BINS * SV_BINS)
    return flat.reshape(HUES, SV_BINS, SV_BINS)


class _Objective:
    """Pixel F1 of a range: ROI pixels are the object, the others background."""

    def __init__(self, inside: _Counts, outside: _Counts) -> None:
        self.inside, self.outside = inside, outside

    def f1(self, b: Bounds) -> float:
        tp = self.inside.count(b)
        fp = self.outside.count(b)
        return 2 * tp / (self.inside.total + tp + fp) if tp else 0.0


_LIMITS = (HUES - 1, HUES - 1, SV_BINS - 1, SV_BINS - 1, SV_BINS - 1, SV_BINS - 1)


def _ascend(objective: _Objective, start: Bounds) -> tuple[Bounds, float]:
    """Set each bound in turn to its best value given the others, until nothing improves."""
    best, score = list(start), objective.f1(start)
    improved = True
    while improved:
        improved = False
        for i, limit in enumerate(_LIMITS):
            for value in range(limit + 1):
                trial = list(best)
                trial[i] = value
                trial_score = objective.f1(tuple(trial))  # type: ignore[arg-type]
                if trial_score > score + 1e-12:
                    best, score, improved = trial, trial_score, True
    return tuple(best), score  # type: ignore[return-value]


#: How far widening may move each bound past the fitted range: hue units, then S and V bins.
WIDEN_HUE = 4
WIDEN_SV_BINS = 6
#: A range that picks hues keeps saturation and value at least this high (unless the fit
#: itself went lower): below, the hue of a pixel is mostly sensor noise.
HUE_MEANINGFUL_S = 32 // SV_STEP
HUE_MEANINGFUL_V = 20 // SV_STEP


def _widened(b: list[int], i: int, fitted: Bounds) -> list[int] | None:
    """`b` with bound `i` moved one bin outwards, or None where it may go no further."""
    out = list(b)
    if i < 2:  # hue bounds move around the circle
        out[i] = (out[i] - 1) % HUES if i == 0 else (out[i] + 1) % HUES
        moved = (fitted[0] - out[0]) % HUES if i == 0 else (out[1] - fitted[1]) % HUES
        span = (out[1] - out[0]) % HUES
        return None if moved > WIDEN_HUE or span >= HUES - 2 else out
    lower = i % 2 == 0
    out[i] += -1 if lower else 1
    if not 0 <= out[i] <= SV_BINS - 1 or abs(out[i] - fitted[i]) > WIDEN_SV_BINS:
        return None
    picks_hue = (fitted[1] - fitted[0]) % HUES < HUES - 2
    floors = {2: HUE_MEANINGFUL_S, 4: HUE_MEANINGFUL_V}
    if picks_hue and i in floors and out[i] < min(floors[i], fitted[i]):
        return None
    return out


def _widen(objective: _Objective, start: Bounds, slack: float) -> Bounds:
    """Move the bound that costs least outwards while the F1 stays within `slack` of start,
    each by a limited margin past the fit."""
    floor = objective.f1(start) * (1 - slack)
    current = list(start)
    while True:
        options = [(objective.f1(tuple(w)), -i, w)  # type: ignore[arg-type]
                   for i in range(6) if (w := _widened(current, i, start)) is not None]
        if not options:
            return tuple(current)  # type: ignore[return-value]
        score, _, chosen = max(options, key=lambda o: (o[0], o[1]))
        if score < floor:
            return tuple(current)  # type: ignore[return-value]
        current = chosen


def _starts(objective: _Objective, count: int = 3) -> list[Bounds]:
    """Hue windows of 11 values over saturated pixels, the best-scoring `count` of them."""
    lo_s, lo_v = 48 // SV_STEP, HUE_MEANINGFUL_V
    scored = sorted(
        ((objective.f1(((h - 5) % HUES, (h + 5) % HUES, lo_s, SV_BINS - 1, lo_v, SV_BINS - 1)),
          -h) for h in range(HUES)), reverse=True)
    starts: list[Bounds] = []
    for _, neg_h in scored:
        h = -neg_h
        if all(min(abs(h - s[0] - 5), HUES - abs(h - s[0] - 5)) > 10 for s in starts):
            starts.append(((h - 5) % HUES, (h + 5) % HUES, lo_s, SV_BINS - 1, lo_v,
                           SV_BINS - 1))
        if len(starts) == count:
            break
    # Also a start over all hues (a black, white or grey object), by value and saturation.
    starts.append((0, HUES - 1, 0, SV_BINS - 1, 0, SV_BINS - 1))
    return starts


def _to_range(b: Bounds) -> HsvRange:
    h0, h1, s0, s1, v0, v1 = b
    return HsvRange((h0, s0 * SV_STEP, v0 * SV_STEP),
                    (h1, s1 * SV_STEP + SV_STEP - 1, v1 * SV_STEP + SV_STEP - 1))


def range_mask(hsv: np.ndarray, rng: HsvRange) -> np.ndarray:
    """The binary mask of one (possibly wrapping) range, as `hsv_mask` computes it."""
    lo, hi = rng.lower, rng.upper
    if lo[0] <= hi[0]:
        return cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
    first = cv2.inRange(hsv, np.array(lo, np.uint8), np.array((HUES - 1, *hi[1:]), np.uint8))
    second = cv2.inRange(hsv, np.array((0, *lo[1:]), np.uint8), np.array(hi, np.uint8))
    return cv2.bitwise_or(first, second)


def pixel_scores(hsv: np.ndarray, roi: Roi, rng: HsvRange) -> tuple[float, float, float]:
    """Precision, recall and F1 of a range's mask against the ROI's pixels, on real pixels."""
    mask = range_mask(hsv, rng) > 0
    inside = np.zeros(mask.shape, bool)
    inside[roi.y:roi.y + roi.h, roi.x:roi.x + roi.w] = True
    tp = int(np.count_nonzero(mask & inside))
    found = int(np.count_nonzero(mask))
    precision = tp / found if found else 0.0
    recall = tp / int(inside.sum())
    f1 = 2 * precision * recall / (precision + recall) if tp else 0.0
    return precision, recall, f1


def propose_mask(image: np.ndarray, roi: Roi, slack: float = 0.01) -> MaskProposal:
    """The HSV range separating the ROI's pixels from the others (see the module text)."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    inside = np.zeros(hsv.shape[:2], bool)
    inside[roi.y:roi.y + roi.h, roi.x:roi.x + roi.w] = True
    objective = _Objective(_Counts(_histogram(hsv[inside])), _Counts(_histogram(hsv[~inside])))
    fitted = [_ascend(objective, s) for s in _starts(objective)]
    best, _ = max(fitted, key=lambda f: f[1])
    chosen = _to_range(_widen(objective, best, slack))
    return MaskProposal(chosen, *pixel_scores(hsv, roi, chosen))
