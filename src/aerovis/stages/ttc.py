"""`time_to_contact`: seconds until a tracked object reaches the camera, from its growth.

Inputs: detections with track ids. Outputs: detections with `ttc_s` (and `distance_m`).
An object of size S at distance Z covers s = f S / Z pixels, so 1/s = Z / (f S) falls
linearly in time while the object approaches at a constant speed, and reaches zero at
contact. Over the last `window_s` seconds of a track (twice that when contact is more than
two windows away: slow growth needs a longer baseline), 1/s with s = sqrt(area_px) is fitted
against `t`; the line's zero gives the time to contact at the current frame, tau = -(1/s
now) / slope, without the half-window lag of a finite difference.

The fit is robust: samples off the line by more than 8 % of the size (frames where the blob
merged with a neighbour or was half hidden) are left out and the line fitted again, and the
slope's standard error counts the residuals' autocorrelation (a small object grows in
one-pixel steps). Each frame's fit comes from sums over the window's samples (two small
matrix products) unless some sample may be an outlier; then from the samples. `ttc_s` is
null, rather than wrong, while the window holds fewer than `min_samples` frames or spans
less than half of `window_s`; when the object is not
approaching, the slope's relative standard error is above `max_slope_error`, or tau exceeds
`max_ttc_s`; when this frame's size is itself off the line (the merge or occlusion is
happening now) or fewer than 70 % of the window's samples are on it. A size off the line the
track's history last fitted (by 8 %, or four times that fit's spread) is kept out of the
history; when that goes on for `min_samples` frames (the merge lasts), the history starts
again from those sizes. `ttc_s` is also null when the object is
smaller than `min_size_px` (its size still enters the history); when the box touches the
frame edge (the window starts again); or when its width and height do not both grow (an
object coming out from behind something grows along one axis only). With a calibration and
the object's true width `size_m`, `distance_m` = fx * size_m / box width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import Field

from aerovis.calibration import Calibration
from aerovis.frame import Detection
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register
from aerovis.tracking.samples import SampleWindow

#: Times to contact from the width and from the height must be within this factor of the
#: area's.
AXIS_AGREEMENT = 2.0
#: A sample whose size is off the fitted line by more than this share is an outlier (a
#: merge, an occlusion), left out of the fit.
OUTLIER_SHARE = 0.08
#: The fit needs at least this share of the window's samples on its line.
MIN_INLIER_SHARE = 0.7
#: Beyond this many windows from contact, the fit uses this many windows of history.
LONG_WINDOWS = 2.0
#: A track unseen this many windows is forgotten.
_FORGET_WINDOWS = 4.0


class TimeToContactParams(Params):
    labels: list[str] | None = Field(None, min_length=1,
                                     description="only these labels (null: every tracked one)")
    window_s: float = Field(1.0, gt=0, le=10, description="fit window, s")
    min_samples: int = Field(8, ge=3, le=1000, description="frames the window needs")
    max_slope_error: float = Field(
        0.1, gt=0, le=1, description="largest relative standard error of the fitted slope")
    max_ttc_s: float = Field(30.0, gt=0, description="longer times to contact are null, s")
    min_size_px: float = Field(
        20.0, ge=0, description="objects smaller than this (sqrt of area_px) get null, px")
    size_m: float | None = Field(None, gt=0,
                                 description="true width of the object, m (for distance_m)")


def fit_time_to_contact(times_s: np.ndarray, sizes_px: np.ndarray,
                        max_slope_error: float = math.inf) -> float | None:
    """Time to contact at the last sample from 1/size fitted linearly in time, or None when
    the object is not approaching or the fit is too uncertain."""
    fit = robust_fit(times_s, sizes_px[:, None] if sizes_px.ndim == 1 else sizes_px)
    if fit is None or fit.slope_error > max_slope_error or not fit.last_inlier:
        return None
    return fit.ttc_s[0]


@dataclass(slots=True)
class ContactFit:
    """1/size against time fitted over a window: the time to contact of each size column,
    the first column's relative slope error and whether its last sample fits the line."""

    ttc_s: list[float | None]
    slope_error: float
    last_inlier: bool
    inlier_share: float
    #: The first column's line, 1/size = intercept + slope * (t - last sample's t).
    intercept: float = math.nan
    slope: float = math.nan
    #: Root mean square of the kept samples' relative size deviations from the line.
    spread: float = 0.0


#: Ones to sum a window by a dot product (cheaper than `ndarray.sum` on a few dozen values);
#: grown when a longer window comes.
_ones = np.ones(256)


def _summer(count: int) -> np.ndarray:
    global _ones
    if count > len(_ones):
        _ones = np.ones(2 * count)
    return _ones[:count]


def _lines(t: np.ndarray, u: np.ndarray) -> tuple[list[float], list[float], float] | None:
    """Least-squares lines u = a + b t, one per column of u: (a, b, sum of squared time
    deviations), or None when the times do not spread. The per-column arithmetic is on
    Python floats: for three columns that is cheaper than numpy's per-call overhead."""
    count = len(t)
    ones = _summer(count)
    sum_t = float(ones @ t)
    sxx = float(t @ t) - sum_t * sum_t / count
    if sxx <= 0:
        return None
    sums = (ones @ u).tolist()
    slopes = [(tu - sum_t * su / count) / sxx
              for tu, su in zip((t @ u).tolist(), sums, strict=True)]
    intercepts = [(su - b * sum_t) / count for su, b in zip(sums, slopes, strict=True)]
    return intercepts, slopes, sxx


def _outlier_limit(share: np.ndarray, among: np.ndarray | None) -> float:
    """The share of the size beyond which a sample is an outlier: `OUTLIER_SHARE`, or three
    robust standard deviations of the samples `among` (all: None), when those jitter more.
    Called only when some sample is beyond `OUTLIER_SHARE`."""
    pool = share if among is None else share[among]
    middle = len(pool) // 2  # the median (upper for an even count), cheaply
    return max(OUTLIER_SHARE, 3.0 * 1.4826 * float(np.partition(pool, middle)[middle]))


def _off_line(u: np.ndarray, sizes: np.ndarray, t: np.ndarray, intercept: float,
              slope: float) -> tuple[np.ndarray, np.ndarray]:
    """Each sample's residual from the line 1/size = intercept + slope t, and its relative
    size deviation (the residual times the size; its magnitude is the outlier test's)."""
    residuals = u - (intercept + slope * t)
    return residuals, residuals * sizes


def robust_fit(times_s: np.ndarray, sizes_px: np.ndarray,
               inverse: np.ndarray | None = None) -> ContactFit | None:
    """Fit 1/size against time for every column of `sizes_px` (n x k), the first column
    deciding which samples are outliers.

    Samples whose size is off the line by more than `OUTLIER_SHARE` (and three robust
    standard deviations) are left out and the lines fitted again: a few frames where the blob
    merged with a neighbour or was half hidden do not bend the line. The slope's standard
    error is inflated by the residuals' lag-one autocorrelation: a small object's size grows
    in one-pixel steps, whose residuals are not independent, and the plain error would claim
    a precision the staircase does not have.

    `inverse`, if given, is 1 / `sizes_px` (the stage keeps it with the samples). The stage
    first fits from sums over its window (`fit_from_sums`, the same result) and calls this
    only when some sample may be an outlier; here too the refit only happens when some
    sample is beyond `OUTLIER_SHARE`."""
    if len(times_s) < 3:
        return None
    t = times_s - times_s[-1]
    u = 1.0 / sizes_px if inverse is None else inverse
    lines = _lines(t, u)
    if lines is None:
        return None
    sizes, u_size = sizes_px[:, 0], u[:, 0]
    residuals, deviations = _off_line(u_size, sizes, t, lines[0][0], lines[1][0])
    last_inlier, inlier_share = True, 1.0
    deviation_squares = float(deviations @ deviations)
    # No sample can be beyond OUTLIER_SHARE when the squares of all of them add up to less:
    # the usual frame, decided without looking at each sample.
    share = np.abs(deviations) if deviation_squares > OUTLIER_SHARE**2 else None
    if share is not None and float(share.max()) > OUTLIER_SHARE:
        inliers = share <= _outlier_limit(share, None)
        if not inliers.all():  # fit again without the outliers, and check against that line
            kept = inliers
            if kept.sum() < 3:
                return None
            lines = _lines(t[kept], u[kept])
            if lines is None:
                return None
            residuals, deviations = _off_line(u_size, sizes, t, lines[0][0], lines[1][0])
            share = np.abs(deviations)
            limit = OUTLIER_SHARE
            if float(share.max()) > limit:
                limit = _outlier_limit(share, kept)
            inliers = share <= limit
            last_inlier, inlier_share = bool(inliers[-1]), float(inliers.mean())
            residuals, deviations = residuals[kept], deviations[kept]
            deviation_squares = float(deviations @ deviations)
    intercept, slope, sxx = lines
    a, b = intercept[0], slope[0]
    dof = len(residuals) - 2
    spread = math.sqrt(deviation_squares / len(deviations))
    if dof <= 0 or b >= 0:
        return ContactFit([None] * u.shape[1], math.inf, last_inlier, inlier_share, a, b, spread)
    squares = float(residuals @ residuals)
    variance = squares / dof
    if len(residuals) > 3 and squares > 0:
        lag = min(max(float(residuals[1:] @ residuals[:-1]) / squares, 0.0), 0.9)
        variance *= (1.0 + lag) / (1.0 - lag)
    slope_error = math.sqrt(variance / sxx) / -b
    ttc = [a_k / -b_k if b_k < 0 and a_k > 0 else None
           for a_k, b_k in zip(intercept, slope, strict=True)]
    return ContactFit(ttc, slope_error, last_inlier, inlier_share, a, b, spread)


#: Columns of a track's sample rows: the time; the box's width and height; then the
#: columns the window's sums are taken over (`_SUMMED`): a one, the time since the track's
#: origin t', 1/size, 1/width, 1/height, the size s and t' s.
_T, _W, _H, _ONE, _TREL, _U, _UW, _UH, _S, _TS = range(10)
_SUMMED = slice(_ONE, _TS + 1)
#: A track's origin moves up to its oldest sample once t' passes this many windows, which
#: keeps the sums' cancellation small on a track followed for hours.
_REBASE_WINDOWS = 4 * LONG_WINDOWS
#: What `fit_from_sums` returns when the sums cannot decide and the samples must be looked at.
NEEDS_SAMPLES = object()


def sample_row(t: float, size: float, width: float, height: float, origin: float
               ) -> tuple[float, ...]:
    """A sample's row in a track's window (see `_T` ...): what the fit needs, computed once."""
    since = t - origin
    return (t, width, height, 1.0, since, 1.0 / size, 1.0 / width if width > 0 else math.inf,
            1.0 / height if height > 0 else math.inf, size, since * size)


def fit_from_sums(rows: np.ndarray) -> ContactFit | object | None:
    """`robust_fit` of a window of sample rows from sums over it, when every sample is on
    the line; else `NEEDS_SAMPLES`.

    Every quantity of the fit is a sum over the samples: the lines' slopes and intercepts,
    the residuals' squares and lag-one products, the squares of the size deviations
    1 - s (a + b t). Two small matrix products give all the sums the fit needs (products
    of the columns `_SUMMED`, and of consecutive rows), instead of a dozen numpy calls on
    the window. When the deviations' squares add up to less than `OUTLIER_SHARE` squared,
    no sample can be an outlier (otherwise each sample's deviation is checked) and the sums
    are the fit. When some sample is an outlier, and when the residuals are too small for
    their sums to keep precision (a sum a million times larger than the result), it says so
    and the caller fits the samples themselves."""
    count = len(rows)
    if count < 3:
        return None
    summed = rows[:, _SUMMED]
    g = (summed.T @ summed).tolist()
    n, sum_t, sum_tt = g[0][0], g[0][1], g[1][1]
    sum_u, sum_tu = g[0][2:5], g[1][2:5]
    if not math.isfinite(sum_u[0] + sum_u[1] + sum_u[2]):
        return NEEDS_SAMPLES  # a zero width or height
    last = float(rows[-1, _TREL])
    if float(rows[0, _TREL]) == last:
        return None  # the times do not spread
    mean_t = sum_t / n
    sxx = sum_tt - sum_t * mean_t
    slopes = [(tu - sum_t * su / n) / sxx for tu, su in zip(sum_tu, sum_u, strict=True)]
    # intercepts at the last sample, as robust_fit has them
    intercepts = [su / n + b * (last - mean_t) for su, b in zip(sum_u, slopes, strict=True)]
    b = slopes[0]
    origin_intercept = sum_u[0] / n - b * mean_t  # at t' = 0
    a0 = origin_intercept
    deviation_squares = (n - 2 * a0 * g[0][5] - 2 * b * g[1][5] + a0 * a0 * g[5][5]
                         + 2 * a0 * b * g[5][6] + b * b * g[6][6])
    if deviation_squares < 1e-12 * n:
        return NEEDS_SAMPLES
    if deviation_squares > OUTLIER_SHARE**2 * (1 - 1e-9):
        # some sample might be beyond OUTLIER_SHARE: look at each, as robust_fit would
        shares = np.abs(rows[:, _S] * (a0 + b * rows[:, _TREL]) - 1.0)
        if float(shares.max()) > OUTLIER_SHARE:
            return NEEDS_SAMPLES
    sum_u0_centred = g[2][2] - sum_u[0] * sum_u[0] / n
    squares = sum_u0_centred - b * (sum_tu[0] - sum_t * sum_u[0] / n)
    if squares < 1e-6 * sum_u0_centred:
        return NEEDS_SAMPLES
    a = intercepts[0]
    spread = math.sqrt(deviation_squares / count)
    dof = count - 2
    if dof <= 0 or b >= 0:
        return ContactFit([None] * 3, math.inf, True, 1.0, a, b, spread)
    variance = squares / dof
    if count > 3:
        lagged = (rows[:-1, _ONE:_U + 1].T @ rows[1:, _ONE:_U + 1]).tolist()
        lag_sum = (lagged[2][2] - a0 * (lagged[2][0] + lagged[0][2])
                   - b * (lagged[2][1] + lagged[1][2]) + a0 * a0 * lagged[0][0]
                   + a0 * b * (lagged[1][0] + lagged[0][1]) + b * b * lagged[1][1])
        lag = min(max(lag_sum / squares, 0.0), 0.9)
        variance *= (1.0 + lag) / (1.0 - lag)
    slope_error = math.sqrt(variance / sxx) / -b
    ttc = [a_k / -b_k if b_k < 0 and a_k > 0 else None
           for a_k, b_k in zip(intercepts, slopes, strict=True)]
    return ContactFit(ttc, slope_error, True, 1.0, a, b, spread)


@register
class TimeToContact(Stage):
    name = "time_to_contact"
    summary = "Time to contact of tracked objects from their growth (and distance from size)."
    Params = TimeToContactParams
    reads = ("detections", "tracks")
    writes = ("detections", "ttc")
    stateful = True

    def __init__(self, params: TimeToContactParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._calibration: Calibration | None = None
        self.reset()

    def labels_used(self) -> frozenset[str]:
        return frozenset(self.params.labels or ())

    def reset(self) -> None:
        self._history: dict[int, SampleWindow] = {}
        self._last_seen: dict[int, float] = {}
        #: Tracks whose last estimate was more than LONG_WINDOWS windows from contact.
        self._far: set[int] = set()
        #: Each track's last fitted line: (time of its last sample, intercept, slope, spread).
        self._lines: dict[int, tuple[float, float, float, float]] = {}
        #: Each track's recent samples off its line, in a row (a merge, an occlusion).
        self._off_line: dict[int, list[tuple[float, float, float, float]]] = {}
        #: Each track's time origin of its window's t' column.
        self._origins: dict[int, float] = {}

    def process(self, ctx: FrameContext) -> None:
        p: TimeToContactParams = self.params
        t = ctx.frame.t
        height, width = ctx.image.shape[:2]
        for detection in ctx.detections:
            if p.labels is not None and detection.label not in p.labels:
                continue
            detection.extra["ttc_s"] = (None if t is None
                                        else self._update(detection, t, (width, height)))
            if p.size_m is not None:
                detection.extra["distance_m"] = self._distance(ctx, detection)
        if t is not None:
            self._forget(t)

    def _update(self, detection: Detection, t: float,
                frame_size: tuple[int, int]) -> float | None:
        p: TimeToContactParams = self.params
        track_id = detection.extra.get("track_id")
        if track_id is None or detection.area_px <= 0:
            return None
        window = self._history.get(track_id)
        if window is None:
            window = self._history[track_id] = SampleWindow(_TS + 1)
        self._last_seen[track_id] = t
        if self._clipped(detection, frame_size):
            window.clear()  # a box cut by the frame edge grows as it enters: not an approach
            self._lines.pop(track_id, None)
            return None
        _, _, w, h = detection.bbox
        size = math.sqrt(detection.area_px)
        sample = (t, size, float(w), float(h))
        if self._off_its_line(track_id, sample):
            return None  # held out of the history: null rather than a wrong value
        self._append(track_id, window, sample)
        window.drop_before(t - LONG_WINDOWS * p.window_s)
        if size < p.min_size_px:
            # a few pixels of blob jitter swamp its growth; its size still goes into the
            # history, the baseline of the estimates once it is larger
            return None
        since = t - p.window_s
        if window.count(since) < p.min_samples or t - window.first_time(since) < p.window_s / 2:
            return None
        # Far from contact the object grows slowly: fit the longer history, which a constant
        # speed leaves unbiased and which halves the jitter. Which one follows the previous
        # frame's estimate, so that each frame needs one fit.
        samples = window.rows() if track_id in self._far else window.rows(since)
        fit = fit_from_sums(samples)
        if fit is NEEDS_SAMPLES:
            fit = robust_fit(samples[:, _T], samples[:, [_S, _W, _H]],
                             samples[:, [_U, _UW, _UH]])
        assert fit is None or isinstance(fit, ContactFit)
        if fit is not None and math.isfinite(fit.slope):
            self._lines[track_id] = (t, fit.intercept, fit.slope, fit.spread)
        if fit is not None and fit.ttc_s[0] is not None and (
                fit.ttc_s[0] > LONG_WINDOWS * p.window_s):
            self._far.add(track_id)
        else:
            self._far.discard(track_id)
        if (fit is None or not fit.last_inlier or fit.inlier_share < MIN_INLIER_SHARE
                or fit.slope_error > p.max_slope_error):
            return None  # not approaching, too uncertain, or this frame's size is off the line
        ttc = fit.ttc_s[0]
        if ttc is None or ttc > p.max_ttc_s:
            return None
        # Width and height must both grow like the area does: an object coming out from
        # behind something grows along one axis only.
        for along in fit.ttc_s[1:]:
            if along is None or not ttc / AXIS_AGREEMENT <= along <= ttc * AXIS_AGREEMENT:
                return None
        return round(ttc, 3)

    def _append(self, track_id: int, window: SampleWindow,
                sample: tuple[float, float, float, float]) -> None:
        """Add a sample (t, size, width, height) to a track's window, its times measured
        from the track's origin: the first sample of the window, moved up to the oldest
        sample kept once it is `_REBASE_WINDOWS` windows old."""
        t = sample[0]
        origin = self._origins.get(track_id) if len(window) else None
        if origin is None:
            origin = self._origins[track_id] = t
        elif t - origin > _REBASE_WINDOWS * self.params.window_s:
            origin = self._origins[track_id] = window.first_time()
            rows = window.rows()
            rows[:, _TREL] = rows[:, _T] - origin
            rows[:, _TS] = rows[:, _TREL] * rows[:, _S]
        window.append(sample_row(t, sample[1], sample[2], sample[3], origin))

    def _off_its_line(self, track_id: int, sample: tuple[float, float, float, float]) -> bool:
        """Whether this frame's size is off the line the track's history fits (by more than
        `OUTLIER_SHARE`, or four times the fit's own spread), so it is kept out of the
        history: a blob that merged with a neighbour or is half hidden. Off-line samples
        that go on for `min_samples` frames are the object's new look (the merge lasts):
        the history starts again from them."""
        line = self._lines.get(track_id)
        off = self._off_line.setdefault(track_id, [])
        if line is None:
            off.clear()
            return False
        t_line, intercept, slope, spread = line
        share = abs(sample[1] * (intercept + slope * (sample[0] - t_line)) - 1.0)
        if share <= max(OUTLIER_SHARE, 4.0 * spread):
            off.clear()
            return False
        off.append(sample)
        if len(off) < self.params.min_samples:
            return True
        window = self._history[track_id]
        window.clear()
        for row in off[:-1]:
            self._append(track_id, window, row)
        off.clear()
        del self._lines[track_id]
        self._far.discard(track_id)
        return False  # the last one goes in as any sample

    @staticmethod
    def _clipped(detection: Detection, frame_size: tuple[int, int]) -> bool:
        x, y, w, h = detection.bbox
        return x <= 0 or y <= 0 or x + w >= frame_size[0] or y + h >= frame_size[1]

    def _forget(self, t: float) -> None:
        horizon = t - _FORGET_WINDOWS * self.params.window_s
        for track_id in [k for k, seen in self._last_seen.items() if seen < horizon]:
            del self._last_seen[track_id]
            self._history.pop(track_id, None)
            self._far.discard(track_id)
            self._lines.pop(track_id, None)
            self._off_line.pop(track_id, None)
            self._origins.pop(track_id, None)

    def _distance(self, ctx: FrameContext, detection: Detection) -> float | None:
        calibration = self.setup.calibration
        width_px = detection.bbox[2]
        if calibration is None:
            ctx.warnings.append("time_to_contact: no --calibration, so distance_m is null")
            return None
        height, width = ctx.image.shape[:2]
        if self._calibration is None or self._calibration.image_size != (width, height):
            self._calibration = calibration.for_size(width, height)
        if width_px <= 0:
            return None
        return round(self._calibration.fx_px * self.params.size_m / width_px, 3)
