"""`aerovis annotate`: draw saved detections on their input, without detecting again."""

from __future__ import annotations

from pathlib import Path

import typer

from aerovis.annotate.replay import annotate_saved
from aerovis.cli.console import Messages


def annotate(
    input_: str = typer.Argument(
        ..., metavar="INPUT", help="The video, image, folder or quoted glob detect ran on."
    ),
    detections: Path = typer.Argument(
        ..., metavar="DETECTIONS", help="The JSON lines `aerovis detect --out` wrote."
    ),
    out: str = typer.Option(
        ..., "--out", "-o",
        help="An .mp4 for a video input; a folder for images (same names).",
    ),
    scale: float = typer.Option(
        1.0, "--scale", help="Shrink the annotated frames by this factor, e.g. 0.5."
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No warnings or summary."),
) -> None:
    """Draw the records of DETECTIONS on the frames of INPUT they were made from.

    Frames are matched by source and frame index; only frames with a record are written.
    A detections file made from another input is refused (exit 2); a missing, broken or
    empty one is exit 3.
    """
    messages = Messages(quiet=quiet)
    stats = annotate_saved(input_, detections, out, scale, warn=messages.warn)
    if stats.ignored_sources:
        messages.warn(f"{stats.ignored_sources} other source(s) in {detections} were not drawn "
                      "(give their inputs in separate runs)")
    messages.info(f"{stats.frames} frames drawn ({stats.frames_with_detections} with "
                  f"detections) into {out}")
