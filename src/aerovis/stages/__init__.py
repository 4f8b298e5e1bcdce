"""The built-in stages; importing this package registers them all."""

from aerovis.stages import circle, color, contours, emit, morphology
from aerovis.stages.base import REGISTRY, FrameContext, Stage

__all__ = ["REGISTRY", "FrameContext", "Stage", "circle", "color", "contours", "emit", "morphology"]
