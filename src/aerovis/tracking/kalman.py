"""A constant-velocity Kalman filter over a box: centre, width and height, and their rates.

State: (cx, cy, w, h) and their rates in pixels and pixels per second. Process noise is a
white acceleration proportional to the box's size (a near object moves more pixels), so one
setting works for small and large boxes; measurement noise is a few percent of the size.
The four coordinates are measured separately with independent noise and start uncorrelated,
so the filter is exactly four independent two-state filters (position and rate), kept here
as plain floats: a tenth of the cost of 8x8 matrix algebra, for ten objects a frame.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Acceleration noise of the centre, and of the width and height, in box sizes per second
#: squared: sizes change more smoothly than positions (and are what occlusion corrupts).
ACCEL_SIZES_S2 = 4.0
SIZE_ACCEL_SIZES_S2 = 3.0
#: Measurement noise of the centre and of the size, in box sizes.
MEASURE_SIZES = 0.04
MEASURE_SIZE_SIZES = 0.04
#: Initial uncertainty of the rates: centre up to ~3 sizes/s, size up to ~0.5 size/s.
_RATE_SIZES = (3.0, 3.0, 0.5, 0.5)


@dataclass(slots=True)
class _Axis:
    """Position, rate and their covariance [[pp, pr], [pr, rr]] along one coordinate."""

    position: float
    rate: float
    pp: float
    pr: float
    rr: float

    def predict(self, dt: float, accel_var: float) -> None:
        self.position += self.rate * dt
        self.pp += dt * (2.0 * self.pr + dt * self.rr) + accel_var * dt**4 / 4.0
        self.pr += dt * self.rr + accel_var * dt**3 / 2.0
        self.rr += accel_var * dt**2

    def update(self, measured: float, noise_var: float) -> None:
        s = self.pp + noise_var
        k_position, k_rate = self.pp / s, self.pr / s
        innovation = measured - self.position
        self.position += k_position * innovation
        self.rate += k_rate * innovation
        self.rr -= k_rate * self.pr
        self.pp, self.pr = (1.0 - k_position) * self.pp, (1.0 - k_position) * self.pr


class BoxKalman:
    """Kalman filter of one box, constant velocity between frames."""

    def __init__(self, box: tuple[float, float, float, float]) -> None:
        size = max(box[2], box[3], 1.0)
        noise = (MEASURE_SIZES, MEASURE_SIZES, MEASURE_SIZE_SIZES, MEASURE_SIZE_SIZES)
        self.axes = [_Axis(float(v), 0.0, (n * size) ** 2, 0.0, (r * size) ** 2)
                     for v, n, r in zip(box, noise, _RATE_SIZES, strict=True)]

    def _size(self) -> float:
        return max(self.axes[2].position, self.axes[3].position, 1.0)

    def predict(self, dt_s: float) -> None:
        """Advance the state by `dt_s` seconds."""
        dt = max(dt_s, 0.0)
        size = self._size()
        for i, axis in enumerate(self.axes):
            accel = ACCEL_SIZES_S2 if i < 2 else SIZE_ACCEL_SIZES_S2
            axis.predict(dt, (accel * size) ** 2)
        for axis in self.axes[2:]:
            axis.position = max(axis.position, 1.0)

    def update(self, box: tuple[float, float, float, float]) -> None:
        """Correct the state with a measured box (cx, cy, w, h)."""
        size = max(box[2], box[3], 1.0)
        for i, (axis, value) in enumerate(zip(self.axes, box, strict=True)):
            noise = MEASURE_SIZES if i < 2 else MEASURE_SIZE_SIZES
            axis.update(float(value), (noise * size) ** 2)

    def hold_size(self) -> None:
        """Take the width and height as constant for now (zero their rates): used when the
        measured size was corrected for occlusion, so no growth is learned from it."""
        spread = (0.05 * self._size()) ** 2
        for axis in self.axes[2:]:
            axis.rate, axis.pr, axis.rr = 0.0, 0.0, spread

    def box(self) -> tuple[float, float, float, float]:
        """The current (cx, cy, w, h)."""
        a = self.axes
        return a[0].position, a[1].position, a[2].position, a[3].position

    def velocity(self) -> tuple[float, float]:
        """The centre's velocity (px/s)."""
        return self.axes[0].rate, self.axes[1].rate
