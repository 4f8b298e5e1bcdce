"""Pixels per metre on the wall for a frame: the calibration, scaled to the frame's size, and
the frame's distance. Shared by the stages that work in metres."""

from __future__ import annotations

from pathlib import Path

from aerovis.calibration import Calibration, load_calibration
from aerovis.errors import CalibrationError
from aerovis.stages.base import FrameContext, StageSetup


def stage_calibration(path: str | None, setup: StageSetup, stage: str) -> Calibration:
    """The command line's `--calibration`, else the stage's own `calibration` file."""
    if setup.calibration is not None:
        return setup.calibration
    if path is None:
        raise CalibrationError(
            f"{stage} needs a calibration",
            "pass --calibration FILE (from `aerovis calibrate`) or set `calibration:` in the stage",
        )
    return load_calibration(setup.resolve(Path(path)))


class WallScale:
    """Converts between pixels and metres on a wall facing the camera."""

    def __init__(self, calibration: Calibration) -> None:
        self._calibration = calibration
        self._by_size: dict[tuple[int, int], Calibration] = {}

    def calibration_for(self, ctx: FrameContext) -> Calibration:
        """The calibration for this frame's size (scaled, or refused for another aspect)."""
        height, width = ctx.image.shape[:2]
        found = self._by_size.get((width, height))
        if found is None:
            found = self._calibration.for_size(width, height)
            self._by_size[(width, height)] = found
        return found

    def px_per_m(self, ctx: FrameContext) -> float | None:
        """Pixels per metre at the frame's distance, or None when the frame has no distance."""
        calibration = self.calibration_for(ctx)
        if ctx.distance_m is None:
            return None
        return calibration.px_per_m(ctx.distance_m)
