"""Multi-object tracking: a constant-velocity Kalman filter per object and optimal assignment."""
