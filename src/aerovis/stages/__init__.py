"""The built-in stages; importing this package registers them all."""

from aerovis.stages import (
    chroma,
    circle,
    classify,
    color,
    contours,
    detect,
    edges,
    emit,
    events,
    filters,
    frames,
    hysteresis,
    intensity,
    light,
    metric,
    morphology,
    panes,
    polygon,
    rims,
    shape,
    steering,
    texture,
    track,
    ttc,
    undistort,
)
from aerovis.stages.base import REGISTRY, FrameContext, Stage

__all__ = [
    "REGISTRY", "FrameContext", "Stage", "chroma", "circle", "classify", "color", "contours",
    "detect", "edges", "emit", "events", "filters", "frames", "hysteresis", "intensity", "light",
    "metric", "morphology", "panes", "polygon", "rims", "shape", "steering", "texture", "track",
    "ttc", "undistort",
]
