"""`undistort`: remove lens distortion with a chessboard calibration's camera matrix.

Inputs: image. Outputs: image.
The remap tables are built once per frame size; each frame then costs one `cv2.remap`.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from aerovis.calibration import Calibration
from aerovis.errors import CalibrationError
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register
from aerovis.stages.scale import WallScale, stage_calibration


class UndistortParams(Params):
    calibration: str | None = Field(
        None, description="calibration file with distortion, relative to the pipeline"
    )


def camera_matrix(calibration: Calibration) -> np.ndarray:
    """The 3x3 intrinsic matrix; the principal point defaults to the image centre."""
    cx, cy = calibration.principal_point()
    return np.array([[calibration.fx_px, 0, cx], [0, calibration.fy_px, cy], [0, 0, 1]])


@register
class Undistort(Stage):
    name = "undistort"
    summary = "Undo lens distortion using a chessboard calibration."
    Params = UndistortParams
    reads = ("image",)
    writes = ("image",)

    def __init__(self, params: UndistortParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        calibration = stage_calibration(params.calibration, setup, self.name)
        if calibration.dist_coeffs is None:
            raise CalibrationError(
                "undistort needs a calibration with distortion coefficients",
                "make one with `aerovis calibrate --chessboard`",
            )
        self._scale = WallScale(calibration)
        self._maps: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def process(self, ctx: FrameContext) -> None:
        height, width = ctx.image.shape[:2]
        maps = self._maps.get((width, height))
        if maps is None:
            calibration = self._scale.calibration_for(ctx)
            matrix = camera_matrix(calibration)
            maps = cv2.initUndistortRectifyMap(
                matrix, np.array(calibration.dist_coeffs), None, matrix, (width, height),
                cv2.CV_16SC2,
            )
            self._maps[(width, height)] = maps
        ctx.image = cv2.remap(ctx.image, maps[0], maps[1], cv2.INTER_LINEAR)
