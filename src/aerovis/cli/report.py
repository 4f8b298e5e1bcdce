"""`aerovis report`: one self-contained HTML page with plots about a run's records."""

from __future__ import annotations

from pathlib import Path

import typer

from aerovis.cli.console import Messages
from aerovis.report.build import write_report


def report(
    detections: Path = typer.Argument(
        ..., metavar="DETECTIONS", help="The JSON lines `aerovis detect --out` wrote."
    ),
    out: Path | None = typer.Option(
        None, "--out", "-o", help="The HTML file to write [default: DETECTIONS with .html]."
    ),
    input_: str | None = typer.Option(
        None, "--input", help="The input the records came from: adds annotated thumbnails."
    ),
    png: Path | None = typer.Option(
        None, "--png", help="Also write every plot as a PNG file into this folder."
    ),
    thumbnails: int = typer.Option(
        24, "--thumbnails", min=1, max=1000,
        help="With --input: at most this many thumbnails, evenly spread over the run.",
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No warnings or summary."),
) -> None:
    """Write a report of DETECTIONS: per source the frames, detections per label, and plots
    (detections per frame, centre, radius and area over time, metric area and confidence).

    The page embeds its images and fetches nothing. Needs matplotlib: pip install
    'aerovis[report]'. Exit 3 when DETECTIONS is missing, broken or has no records, or an
    output cannot be written.
    """
    messages = Messages(quiet=quiet)
    result = write_report(detections, out, input_, png, thumbnails, warn=messages.warn)
    extra = f", {len(result.pngs)} PNG file(s) in {png}" if png is not None else ""
    thumbs = f", {result.thumbnails} thumbnail(s)" if input_ else ""
    messages.info(f"report of {result.frames} frames from {result.sources} source(s) written "
                  f"to {result.html}{thumbs}{extra}")
