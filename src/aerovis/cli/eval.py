"""`aerovis eval`: score detections against truth and gate CI on the result."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import typer
from rich import box
from rich.console import Console
from rich.table import Table

from aerovis.cli.console import Messages
from aerovis.errors import UsageError
from aerovis.evaluation.correspond import pair_frames
from aerovis.evaluation.gates import Gates, check
from aerovis.evaluation.matching import MATCH_MODES, MatchMode
from aerovis.evaluation.metrics import LabelScore, Report, evaluate
from aerovis.evaluation.records import read_records
from aerovis.evaluation.summary import Summary, summarise


def eval_command(
    detections: Path = typer.Argument(
        ..., metavar="DETECTIONS",
        help="JSON lines written by `aerovis detect`; `-` reads them from stdin."
    ),
    truth: Path | None = typer.Argument(
        None, metavar="TRUTH",
        help="Truth in the same record format (a reviewed golden output works too). Without "
        "it, eval only counts the detections.",
    ),
    match: str = typer.Option(
        "iou", "--match", help="How a detection matches a truth object: `iou` (boxes overlap "
        "by at least --iou) or `center` (its centre inside the truth box)."
    ),
    min_iou: float = typer.Option(0.5, "--iou", help="Smallest box IoU of a match, in (0, 1]."),
    labels: list[str] = typer.Option(
        [], "--label", "-l", help="Score only this label (repeatable)."
    ),
    subset: bool = typer.Option(
        False, "--subset", help="Score only the sources and frames the detections have "
        "(a run with --stride or --max-frames); otherwise missing ones are an error."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the scores as one JSON object."),
    min_recall: float | None = typer.Option(
        None, "--min-recall", help="Gate: every label's recall at least this (0..1)."
    ),
    min_precision: float | None = typer.Option(
        None, "--min-precision", help="Gate: every label's precision at least this (0..1)."
    ),
    max_area_error: float | None = typer.Option(
        None, "--max-area-error",
        help="Gate: every label's mean relative area_m2 error at most this (0.03 = 3 %).",
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No gate summary on stderr."),
) -> None:
    """Score DETECTIONS against TRUTH: per label precision, recall, F1, centre and area error.

    Sources match by the end of their paths (samples/clip.mp4 and clip.mp4), frames by index;
    sources or frames that do not correspond are an error (exit 2). Gates exit 5 when one
    fails, naming it on one line.
    """
    gates = _gates(min_recall, min_precision, max_area_error)
    mode = _mode(match)
    if not 0 < min_iou <= 1:
        raise UsageError(f"--iou must be in (0, 1] (got {min_iou:g})", "e.g. --iou 0.5")
    if truth is not None and str(detections) == str(truth) == "-":
        raise UsageError("DETECTIONS and TRUTH cannot both be - (standard input holds one file)",
                         "give the truth as a file: aerovis detect ... | aerovis eval - "
                         "truth.jsonl")
    found = read_records(detections, "detections")
    if truth is None:
        if gates.any():
            raise UsageError("gates (--min-recall, --min-precision, --max-area-error) need a "
                             "TRUTH file", "give it after DETECTIONS: aerovis eval det.jsonl "
                             "truth.jsonl --min-recall 0.95")
        _print_summary(summarise(found), as_json)
        return
    expected = read_records(truth, "truth")
    report = evaluate(pair_frames(found, expected, subset=subset), mode, min_iou, labels)
    present = {b.label for r in (*found, *expected) for b in r.boxes}
    for label in dict.fromkeys(labels):
        if label not in present:
            Messages(quiet).warn(f"label {label!r} is in neither file (labels there: "
                                 f"{', '.join(sorted(present)) or 'none'})")
    _print_report(report, as_json)
    check(report, gates)
    if gates.any():
        Messages(quiet).info(f"gate passed ({report.frames} frames, "
                             f"{len(report.labels)} label(s))")


def _mode(match: str) -> MatchMode:
    if match not in MATCH_MODES:
        raise UsageError(f"unknown --match {match!r}", f"use one of {', '.join(MATCH_MODES)}")
    return match  # type: ignore[return-value]


def _gates(recall: float | None, precision: float | None, area: float | None) -> Gates:
    for flag, value in (("--min-recall", recall), ("--min-precision", precision)):
        if value is not None and not 0 <= value <= 1:
            raise UsageError(f"{flag} must be in 0..1 (got {value:g})", f"e.g. {flag} 0.95")
    if area is not None and not 0 <= area < math.inf:
        raise UsageError(f"--max-area-error must be a number >= 0 (got {area:g})",
                         "it is a fraction: 0.03 for 3 %")
    return Gates(recall, precision, area)


def _stdout() -> Console:
    """A console for the table: the terminal's width, or wide enough in a pipe or CI log."""
    tty = sys.stdout.isatty()
    return Console(highlight=False, width=None if tty else 140, no_color=not tty)


def _fmt(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{value * 100:.1f} %"


def _row(table: Table, row: LabelScore) -> None:
    table.add_row(row.label, str(row.truth), str(row.detected), str(row.matched),
                  _fmt(row.precision), _fmt(row.recall), _fmt(row.f1),
                  _fmt(row.center_error_median_px, 2), _fmt(row.center_error_p95_px, 2),
                  _pct(row.area_error_mean), str(row.false_on_empty))


def _print_report(report: Report, as_json: bool) -> None:
    if as_json:
        print(json.dumps(report.to_json()), flush=True)
        return
    rule = f"IoU >= {report.min_iou:g}" if report.match == "iou" else "centre inside truth box"
    console = _stdout()
    console.print(f"{report.frames} frames ({report.empty_frames} without truth objects) of "
                  f"{report.sources} source(s), matched by {rule}")
    table = Table(box=box.SIMPLE_HEAD)
    for name in ("label", "truth", "found", "matched", "precision", "recall", "F1",
                 "centre px med", "p95", "area err", "false on empty"):
        table.add_column(name, justify="left" if name == "label" else "right")
    for row in report.labels:
        _row(table, row)
    if len(report.labels) > 1:
        table.add_section()
        _row(table, report.overall)
    console.print(table)


def _print_summary(summary: Summary, as_json: bool) -> None:
    if as_json:
        print(json.dumps(summary.to_json()), flush=True)
        return
    console = _stdout()
    console.print(f"{summary.frames} frames of {summary.sources} source(s), "
                  f"{summary.frames_with_detections} with detections (no truth given)")
    table = Table(box=box.SIMPLE_HEAD)
    for name in ("label", "detections", "frames"):
        table.add_column(name, justify="left" if name == "label" else "right")
    for row in summary.labels:
        table.add_row(row.label, str(row.detections), str(row.frames))
    console.print(table)
