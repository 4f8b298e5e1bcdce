"""Put a report together: records → series → plots (and thumbnails) → one HTML file.

The page is written under a temporary name and renamed, so a failed run leaves no half
page; `--png DIR` gets the same plots as PNG files named after the source and the plot.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from aerovis.errors import OutputError
from aerovis.outputs import refuse_outputs_that_are_inputs, write_whole
from aerovis.records import load_frame_records
from aerovis.report.contact import contact_sheet
from aerovis.report.page import SourceSection, render_page
from aerovis.report.plots import load_pyplot, render_plots
from aerovis.report.series import group_by_source, source_series
from aerovis.sinks.annotated_images import prepare_folder


@dataclass
class ReportResult:
    """What was written."""

    html: Path
    sources: int
    frames: int
    pngs: list[Path]
    thumbnails: int


def default_report_path(detections: Path) -> Path:
    """`det.jsonl` → `det.html`, beside it."""
    return detections.with_suffix(".html")


def slug(text: str) -> str:
    """A file-name-safe form of a source name."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text.replace("\\", "/").rsplit("/", 1)[-1]) or "source"


def write_report(detections: Path, out: Path | None = None, input_text: str | None = None,
                 png_dir: Path | None = None, thumbnails: int = 24,
                 warn: Callable[[str], None] = lambda message: None) -> ReportResult:
    """Write the HTML report of `detections` (and PNGs into `png_dir`)."""
    load_pyplot()  # say that matplotlib is missing before reading anything
    out = out or default_report_path(detections)
    inputs = [detections] + ([Path(input_text)] if input_text else [])
    refuse_outputs_that_are_inputs([("-o", out)], inputs)
    if png_dir is not None:
        prepare_folder(png_dir)
    records = load_frame_records(detections)
    groups = group_by_source(records)
    thumbs = contact_sheet(input_text, records, thumbnails, warn=warn) if input_text else []
    sections = []
    for source, source_records in groups.items():
        series = source_series(source, source_records)
        plots, notes = render_plots(series)
        mine = [t for t in thumbs if t.source == source]
        sections.append(SourceSection(series, plots, notes, mine))
    page = render_page(f"aerovis report: {detections.name}", sections,
                       thumbnails if input_text else None)
    _write_atomically(out, page)
    pngs = _write_pngs(png_dir, sections) if png_dir is not None else []
    return ReportResult(out, len(sections), len(records), pngs, len(thumbs))


def _write_atomically(path: Path, text: str) -> None:
    try:
        write_whole(path, text)
    except OSError as exc:
        raise OutputError(f"cannot write report {path}: {exc.strerror}",
                          "check that its folder exists and is writable") from None


def _write_pngs(folder: Path, sections: list[SourceSection]) -> list[Path]:
    written = []
    names = [slug(s.series.source) for s in sections]
    for number, (section, name) in enumerate(zip(sections, names, strict=True)):
        prefix = name if names.count(name) == 1 else f"{number:02d}-{name}"
        for plot in section.plots:
            path = folder / f"{prefix}-{plot.name}.png"
            try:
                path.write_bytes(plot.png)
            except OSError as exc:
                raise OutputError(f"cannot write {path}: {exc.strerror}",
                                  "check the folder's permissions and free space") from None
            written.append(path)
    return written
