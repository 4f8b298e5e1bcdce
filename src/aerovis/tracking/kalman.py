"""A constant-velocity Kalman filter over a box: centre, width and height, and their rates.

State: (cx, cy, w, h) and their rates in pixels and pixels per second. Process noise is a
white acceleration proportional to the box's size (a near object moves more pixels), so one
setting works for small and large boxes; measurement noise is a few percent of the size.
The four coordinates are measured separately with independent noise and start uncorrelated,
so the filter is exactly four independent two-state filters (position and rate), kept here
as plain floats: a tenth of the cost of 8x8 matrix algebra, for ten objects a frame. (A
numpy version over all tracks at once costs about as much at ten tracks: a dozen array
calls of about a microsecond each.)
"""

from __future__ import annotations

#: Acceleration noise of the centre, and of the width and height, in box sizes per second
#: squared: sizes change more smoothly than positions (and are what occlusion corrupts).
ACCEL_SIZES_S2 = 4.0
SIZE_ACCEL_SIZES_S2 = 3.0
#: Measurement noise of the centre and of the size, in box sizes.
MEASURE_SIZES = 0.04
MEASURE_SIZE_SIZES = 0.04
#: Initial uncertainty of the rates: centre up to ~3 sizes/s, size up to ~0.5 size/s.
_RATE_SIZES = (3.0, 3.0, 0.5, 0.5)


#: Acceleration noise of each coordinate (cx, cy, w, h), in box sizes per second squared.
_ACCEL = (ACCEL_SIZES_S2, ACCEL_SIZES_S2, SIZE_ACCEL_SIZES_S2, SIZE_ACCEL_SIZES_S2)
#: Measurement noise of each coordinate, in box sizes.
_NOISE = (MEASURE_SIZES, MEASURE_SIZES, MEASURE_SIZE_SIZES, MEASURE_SIZE_SIZES)


class BoxKalman:
    """Kalman filter of one box, constant velocity between frames.

    Each coordinate i has a position, a rate and their covariance [[pp, pr], [pr, rr]],
    kept in five lists of four floats (one slot per coordinate) and updated in plain loops:
    the filter runs for every track on every frame."""

    __slots__ = ("position", "pp", "pr", "rate", "rr")

    def __init__(self, box: tuple[float, float, float, float]) -> None:
        size = max(box[2], box[3], 1.0)
        self.position = [float(v) for v in box]
        self.rate = [0.0, 0.0, 0.0, 0.0]
        self.pp = [(n * size) ** 2 for n in _NOISE]
        self.pr = [0.0, 0.0, 0.0, 0.0]
        self.rr = [(r * size) ** 2 for r in _RATE_SIZES]

    def _size(self) -> float:
        return max(self.position[2], self.position[3], 1.0)

    def predict(self, dt_s: float) -> tuple[float, float, float, float]:
        """Advance the state by `dt_s` seconds; the predicted (cx, cy, w, h)."""
        dt = 0.0 if dt_s < 0.0 else dt_s  # max(dt_s, 0.0), without the call
        position, rate, pp, pr, rr = self.position, self.rate, self.pp, self.pr, self.rr
        size = position[3] if position[3] > position[2] else position[2]
        size = 1.0 if size < 1.0 else size
        dt2, dt3, dt4 = dt**2, dt**3, dt**4
        for i, accel in enumerate(_ACCEL):
            accel_var = (accel * size) ** 2
            r = rr[i]
            position[i] += rate[i] * dt
            pp[i] += dt * (2.0 * pr[i] + dt * r) + accel_var * dt4 / 4.0
            pr[i] += dt * r + accel_var * dt3 / 2.0
            rr[i] = r + accel_var * dt2
        if position[2] < 1.0:
            position[2] = 1.0
        if position[3] < 1.0:
            position[3] = 1.0
        return position[0], position[1], position[2], position[3]

    def update(self, box: tuple[float, float, float, float]) -> None:
        """Correct the state with a measured box (cx, cy, w, h)."""
        size = max(box[2], box[3], 1.0)
        position, rate, pp, pr, rr = self.position, self.rate, self.pp, self.pr, self.rr
        for i, noise in enumerate(_NOISE):
            p, c = pp[i], pr[i]
            s = p + (noise * size) ** 2
            k_position, k_rate = p / s, c / s
            innovation = box[i] - position[i]
            position[i] += k_position * innovation
            rate[i] += k_rate * innovation
            rr[i] -= k_rate * c
            pp[i], pr[i] = (1.0 - k_position) * p, (1.0 - k_position) * c

    def hold_size(self) -> None:
        """Take the width and height as constant for now (zero their rates): used when the
        measured size was corrected for occlusion, so no growth is learned from it."""
        spread = (0.05 * self._size()) ** 2
        for i in (2, 3):
            self.rate[i], self.pr[i], self.rr[i] = 0.0, 0.0, spread

    def box(self) -> tuple[float, float, float, float]:
        """The current (cx, cy, w, h)."""
        p = self.position
        return p[0], p[1], p[2], p[3]

    def velocity(self) -> tuple[float, float]:
        """The centre's velocity (px/s)."""
        return self.rate[0], self.rate[1]
