"""A constant-velocity Kalman filter over a box: centre, width and height, and their rates.

State: [cx, cy, w, h, vcx, vcy, vw, vh] in pixels and pixels per second. Process noise is a
white acceleration proportional to the box's size (a near object moves more pixels), so one
setting works for small and large boxes; measurement noise is a few percent of the size.
"""

from __future__ import annotations

import numpy as np

#: Acceleration noise of the centre, and of the width and height, in box sizes per second
#: squared: sizes change more smoothly than positions (and are what occlusion corrupts).
ACCEL_SIZES_S2 = 4.0
SIZE_ACCEL_SIZES_S2 = 3.0
#: Measurement noise of the centre and of the size, in box sizes.
MEASURE_SIZES = 0.04
MEASURE_SIZE_SIZES = 0.04
_H = np.hstack([np.eye(4), np.zeros((4, 4))])


class BoxKalman:
    """Kalman filter of one box, constant velocity between frames."""

    def __init__(self, box: tuple[float, float, float, float]) -> None:
        cx, cy, w, h = box
        self.x = np.array([cx, cy, w, h, 0.0, 0.0, 0.0, 0.0])
        size = max(w, h, 1.0)
        # Position known to the measurement noise; velocity unknown (up to ~3 sizes per s),
        # size rates small (approaching objects grow by well under one size per second).
        self.P = np.diag([(MEASURE_SIZES * size) ** 2] * 2 + [(MEASURE_SIZE_SIZES * size) ** 2] * 2
                         + [(3.0 * size) ** 2] * 2 + [(0.5 * size) ** 2] * 2)

    def _size(self) -> float:
        return max(float(self.x[2]), float(self.x[3]), 1.0)

    def predict(self, dt_s: float) -> None:
        """Advance the state by `dt_s` seconds."""
        dt = max(dt_s, 0.0)
        F = np.eye(8)
        F[:4, 4:] = np.eye(4) * dt
        # Discrete white-noise acceleration: position dt^4/4, cross dt^3/2, velocity dt^2.
        block = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
        Q = np.zeros((8, 8))
        for i in range(4):
            accel = ACCEL_SIZES_S2 if i < 2 else SIZE_ACCEL_SIZES_S2
            Q[np.ix_([i, i + 4], [i, i + 4])] = block * (accel * self._size()) ** 2
        self.x = F @ self.x
        self.x[2:4] = np.maximum(self.x[2:4], 1.0)
        self.P = F @ self.P @ F.T + Q

    def update(self, box: tuple[float, float, float, float]) -> None:
        """Correct the state with a measured box (cx, cy, w, h)."""
        z = np.asarray(box, dtype=float)
        size = max(z[2], z[3], 1.0)
        R = np.diag([(MEASURE_SIZES * size) ** 2] * 2 + [(MEASURE_SIZE_SIZES * size) ** 2] * 2)
        S = _H @ self.P @ _H.T + R
        K = self.P @ _H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (z - _H @ self.x)
        self.P = (np.eye(8) - K @ _H) @ self.P

    def hold_size(self) -> None:
        """Take the width and height as constant for now (zero their rates): used when the
        measured size was corrected for occlusion, so no growth is learned from it."""
        self.x[6:8] = 0.0
        self.P[6:8, :] = 0.0
        self.P[:, 6:8] = 0.0
        self.P[6, 6] = self.P[7, 7] = (0.05 * max(float(self.x[2]), float(self.x[3]), 1.0)) ** 2

    def box(self) -> tuple[float, float, float, float]:
        """The current (cx, cy, w, h)."""
        return tuple(float(v) for v in self.x[:4])  # type: ignore[return-value]

    def velocity(self) -> tuple[float, float]:
        """The centre's velocity (px/s)."""
        return float(self.x[4]), float(self.x[5])
