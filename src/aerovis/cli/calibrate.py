"""`aerovis calibrate`: write a camera calibration from a reference picture or chessboards."""

from __future__ import annotations

import re
from pathlib import Path

import typer

from aerovis.calibrate import (
    calibrate_from_chessboards,
    calibrate_from_reference,
    parse_board,
    parse_roi,
)
from aerovis.cli.console import Messages
from aerovis.errors import OutputError, PipelineError, UsageError
from aerovis.outputs import refuse_outputs_that_are_inputs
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
    force: bool = typer.Option(False, "--force", help="Overwrite an existing calibration file."),
) -> None:
    """Calibrate the camera and write a calibration YAML; its path is printed on stdout.

    With --area and --dist (seed 001's method): the pipeline finds the reference object in one
    picture, and its pixel area fixes the focal length through the pinhole model. With
    --chessboard and --square-m: camera matrix and lens distortion from several pictures of a
    flat chessboard (3 at least, 10 or more recommended); the reprojection error of each and
    overall is printed on stderr, with a warning when the views leave the focal length
    uncertain. An existing calibration file is kept unless --force.
    """
    messages = Messages()
    if out is None and not CAMERA_NAME.fullmatch(camera):
        raise UsageError(f"--camera {camera!r}: a camera name is letters, digits, '.', '_' "
                         "and '-', starting with a letter or digit (it names the file in "
                         "calibrations/)", "e.g. --camera tello, or give --out FILE")
    read = [*images, *_pipeline_file(pipeline)]
    if out is not None:
        _refuse_to_overwrite(out, read, force)
    report: list[str] = []  # printed once the file is written
    warnings: list[str] = []
    if chessboard is not None and (area is not None or dist is not None or roi is not None):
        raise UsageError("--chessboard and the reference object's --area, --dist and --roi "
                         "are two ways to calibrate; give one",
                         "--chessboard COLSxROWS --square-m S PICTURES..., or --area A --dist D "
                         "PICTURE")
    if chessboard is None and square_m is not None:
        raise UsageError("--square-m is the chessboard's square", "give it with --chessboard")
    if chessboard is not None:
        if square_m is None:
            raise UsageError("--chessboard needs --square-m, the size of one square in metres")
        result = calibrate_from_chessboards(images, parse_board(chessboard), square_m, camera)
        calibration = result.calibration
        report = [f"  {name}: reprojection error {error_px:.3f} px"
                  for name, error_px in result.per_view_px]
        fx_sd, fy_sd = result.focal_sd_px
        report.append(f"{result.views} views, reprojection error RMS {result.rms_px:.3f} px, "
                      f"fx {calibration.fx_px:.1f} +/- {fx_sd:.1f} px, "
                      f"fy {calibration.fy_px:.1f} +/- {fy_sd:.1f} px, "
                      f"board tilted over {result.tilt_spread_deg:.0f} degrees")
        warnings = result.warnings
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
        report = [f"reference {reference.reference.area_px:.0f} px at bbox "
                  f"{list(reference.reference.bbox)}: focal length {calibration.fx_px:.1f} px"]
    width, height = calibration.image_size
    path = out or Path("calibrations") / f"{camera}-{width}x{height}.yaml"
    if out is None:
        _refuse_to_overwrite(path, read, force)
    try:
        calibration.save(path)
    except OSError as exc:
        raise OutputError(f"cannot write calibration {path}: {exc.strerror}",
                          "check that the folder is writable") from None
    for line in report:
        messages.info(line)
    for warning in warnings:
        messages.warn(warning)
    print(path)


#: A camera name: one file name in calibrations/, never a path out of it.
CAMERA_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def _pipeline_file(pipeline: str) -> list[Path]:
    """The pipeline's file, to keep --out off it (none for a name that is not one: the
    run that uses it says so)."""
    try:
        return [resolve_pipeline(pipeline)]
    except PipelineError:
        return []


def _refuse_to_overwrite(path: Path, read: list[Path], force: bool) -> None:
    """Never write over a picture or the pipeline being read; over another calibration only
    with --force."""
    refuse_outputs_that_are_inputs([("--out", path)], read)
    if path.exists() and not force:
        raise UsageError(f"{path} already exists",
                         "pass --force to overwrite it, or --out another file")
