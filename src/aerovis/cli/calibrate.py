"""`aerovis calibrate`: write a camera calibration from a reference picture or chessboards."""

from __future__ import annotations

from pathlib import Path

import typer

from aerovis.calibrate import (
    calibrate_from_chessboards,
    calibrate_from_reference,
    parse_board,
    parse_roi,
)
from aerovis.errors import UsageError
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.shipped import resolve_pipeline

DEFAULT_CALIBRATION_PIPELINE = "entry-points"


def calibrate(
    images: list[Path] = typer.Argument(
        ..., metavar="IMAGE", help="The reference picture, or the chessboard pictures."
    ),
    area: float | None = typer.Option(
        None, "--area", help="Area of the reference object, m^2 (e.g. 0.22)."
    ),
    dist: float | None = typer.Option(
        None, "--dist", help="Camera-to-object distance in the picture, m (e.g. 1)."
    ),
    roi: str | None = typer.Option(
        None, "--roi", help="x,y,w,h: take the object whose centre lies in this box."
    ),
    pipeline: str = typer.Option(
        DEFAULT_CALIBRATION_PIPELINE, "--pipeline", "-p",
        help="Pipeline that finds the reference object.",
    ),
    chessboard: str | None = typer.Option(
        None, "--chessboard", help="COLSxROWS inner corners: calibrate from chessboard pictures."
    ),
    square_m: float | None = typer.Option(
        None, "--square-m", help="Chessboard square size, m (with --chessboard)."
    ),
    camera: str = typer.Option("camera", "--camera", help="Camera name, used in the file name."),
    out: Path | None = typer.Option(
        None, "--out", "-o", help="Calibration file [default: calibrations/CAMERA-WxH.yaml]."
    ),
) -> None:
    """Calibrate the camera and write a calibration YAML; its path is printed on stdout.

    With --area and --dist (seed 001's method): the pipeline finds the reference object in one
    picture, and its pixel area fixes the focal length through the pinhole model. With
    --chessboard and --square-m: camera matrix and lens distortion from several pictures of a
    flat chessboard; the reprojection error is printed on stderr.
    """
    if chessboard is not None:
        if square_m is None:
            raise UsageError("--chessboard needs --square-m, the size of one square in metres")
        result = calibrate_from_chessboards(images, parse_board(chessboard), square_m, camera)
        calibration = result.calibration
        typer.echo(f"aerovis: {result.views} views, reprojection error RMS "
                   f"{result.rms_px:.3f} px, fx {calibration.fx_px:.1f} px, "
                   f"fy {calibration.fy_px:.1f} px", err=True)
    else:
        if area is None or dist is None:
            raise UsageError("give --area and --dist (reference object), or --chessboard")
        if len(images) != 1:
            raise UsageError(f"a reference calibration takes one picture, got {len(images)}")
        spec = load_pipeline_file(resolve_pipeline(pipeline))
        reference = calibrate_from_reference(
            images[0], area, dist, spec, roi=parse_roi(roi) if roi else None, camera=camera
        )
        calibration = reference.calibration
        typer.echo(f"aerovis: reference {reference.reference.area_px:.0f} px at bbox "
                   f"{list(reference.reference.bbox)}: focal length {calibration.fx_px:.1f} px",
                   err=True)
    width, height = calibration.image_size
    path = out or Path("calibrations") / f"{camera}-{width}x{height}.yaml"
    try:
        calibration.save(path)
    except OSError as exc:
        raise UsageError(f"cannot write calibration {path}: {exc.strerror}") from None
    print(path)
