"""The built-in stages; importing this package registers them all."""

from aerovis.stages import (
    circle,
    classify,
    color,
    contours,
    detect,
    edges,
    emit,
    filters,
    hysteresis,
    intensity,
    light,
    metric,
    morphology,
    polygon,
    undistort,
)
from aerovis.stages.base import REGISTRY, FrameContext, Stage

__all__ = [
    "REGISTRY", "FrameContext", "Stage", "circle", "classify", "color", "contours", "detect",
    "edges", "emit", "filters", "hysteresis", "intensity", "light", "metric", "morphology",
    "polygon", "undistort",
]
