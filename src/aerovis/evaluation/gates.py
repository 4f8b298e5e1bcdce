"""CI gates on an evaluation: minimum recall and precision, maximum area error, per label.

Each gate applies to every label row that it can measure; a measure that cannot be taken
(no truth objects for recall, no detections for precision, no detected `area_m2` for area
error) fails the gate rather than passing it silently.
"""

from __future__ import annotations

from dataclasses import dataclass

from aerovis.errors import AerovisError, ExitCode
from aerovis.evaluation.metrics import LabelScore, Report


class GateFailed(AerovisError):
    """An `aerovis eval` gate failed (exit 5)."""

    exit_code = ExitCode.GATE


@dataclass(frozen=True)
class Gates:
    """The thresholds given on the command line (None: not gated)."""

    min_recall: float | None = None
    min_precision: float | None = None
    max_area_error: float | None = None

    def any(self) -> bool:
        return any(v is not None for v in (self.min_recall, self.min_precision,
                                           self.max_area_error))


def _recall(row: LabelScore, bound: float) -> str | None:
    if row.truth == 0:
        return None if row.detected else f"{row.label}: no truth objects to measure recall"
    assert row.recall is not None
    if row.recall < bound:
        return f"{row.label} recall {row.recall:.3f} < --min-recall {bound:g}"
    return None


def _precision(row: LabelScore, bound: float) -> str | None:
    if row.detected == 0:
        return f"{row.label} precision undefined (no detections) for --min-precision {bound:g}"
    assert row.precision is not None
    if row.precision < bound:
        return f"{row.label} precision {row.precision:.3f} < --min-precision {bound:g}"
    return None


def _area(row: LabelScore, bound: float) -> str | None:
    if row.area_truths == 0:
        return None
    if row.area_error_mean is None:
        return (f"{row.label}: no matched detection has area_m2 for --max-area-error "
                "(run detect with --calibration and --distance)")
    if row.area_error_mean > bound:
        return (f"{row.label} area error {row.area_error_mean:.3f} > --max-area-error "
                f"{bound:g}")
    return None


def failures(report: Report, gates: Gates) -> list[str]:
    """What failed, one phrase per label and gate, in label order."""
    found: list[str] = []
    for row in report.labels:
        if gates.min_recall is not None:
            found.append(_recall(row, gates.min_recall) or "")
        if gates.min_precision is not None and (row.truth or row.detected):
            found.append(_precision(row, gates.min_precision) or "")
        if gates.max_area_error is not None:
            found.append(_area(row, gates.max_area_error) or "")
    if gates.max_area_error is not None and not any(r.area_truths for r in report.labels):
        found.append("the truth has no area_m2 for --max-area-error")
    if gates.min_recall is not None and report.overall.truth == 0:
        found.append("the truth has no objects to measure recall on")
    return [f for f in found if f]


def check(report: Report, gates: Gates) -> None:
    """Raise GateFailed naming every failed gate, on one line."""
    failed = failures(report, gates)
    if failed:
        raise GateFailed("gate failed: " + "; ".join(dict.fromkeys(failed)))
