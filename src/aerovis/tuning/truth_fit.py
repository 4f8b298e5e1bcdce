"""`tune INPUT --truth`: search a pipeline's numbers for the best F1 against truth.

Each candidate is the pipeline with some numbers changed, validated by the loader (an invalid
one, e.g. a lower saturation above the upper, scores nothing), run over every frame of the
inputs and scored with `aerovis eval`'s rules: per frame and label, IoU >= 0.5 by default;
F1 over all labels. Every frame run must have truth (sources match by the end of their paths).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from aerovis.errors import AerovisError, PipelineError, UsageError
from aerovis.evaluation.correspond import pair_frames
from aerovis.evaluation.matching import MatchMode
from aerovis.evaluation.metrics import Report, evaluate
from aerovis.evaluation.records import Box, Record
from aerovis.frame import Detection
from aerovis.pipeline.loader import PipelineSpec
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.tuning.frames import FrameStore
from aerovis.tuning.params import NumericParam
from aerovis.tuning.pipeline_yaml import dump, read_raw, validate_text, with_values
from aerovis.tuning.search import SearchResult, Values, search


def _box(detection: Detection) -> Box:
    area = detection.extra.get("area_m2")
    return Box(detection.label, tuple(int(v) for v in detection.bbox),  # type: ignore[arg-type]
               (float(detection.center[0]), float(detection.center[1])),
               None if area is None else float(area))


@dataclass
class TruthScorer:
    """Runs a pipeline over the stored frames and scores it against the truth records."""

    frames: FrameStore
    truth: Sequence[Record]
    mode: MatchMode = "iou"
    min_iou: float = 0.5

    def report(self, spec: PipelineSpec) -> Report:
        runner = PipelineRunner(spec)
        records: list[Record] = []
        current: int | None = None
        for ordinal, frame in self.frames.frames():
            if ordinal != current:
                runner.start_source()
                current = ordinal
            boxes = tuple(_box(d) for d in runner.process(frame))
            records.append(Record(frame.source, frame.index, boxes, 0))
        return evaluate(pair_frames(records, self.truth, subset=True), self.mode, self.min_iou)


@dataclass(frozen=True)
class TruthTuning:
    """The search's outcome, the scores of start and best, and the tuned pipeline's text."""

    result: SearchResult
    start_report: Report
    best_report: Report
    params: list[NumericParam]
    pipeline_text: str


def tune_on_truth(spec: PipelineSpec, params: list[NumericParam], scorer: TruthScorer,
                  evaluations: int, budget_s: float, seed: int, header: str,
                  on_step: Callable[[int, float], None] | None = None) -> TruthTuning:
    """Search `params` of `spec` for the highest F1 and build the tuned pipeline text."""
    assert spec.path is not None
    raw = read_raw(spec.path)
    base_dir = spec.path.resolve().parent
    where = Path(spec.path)

    def candidate(values: Values) -> PipelineSpec | None:
        text = dump(with_values(raw, spec, values), "")
        try:
            return validate_text(text, where, base_dir)
        except PipelineError:
            return None

    start_report = scorer.report(spec)  # correspondence errors surface before the search
    if start_report.overall.truth == 0:
        raise UsageError(f"the {start_report.frames} frame(s) searched hold no truth object, "
                         "so there is no F1 to improve",
                         "use more frames (a smaller --stride) or truth with objects in them")
    start_key = tuple(p.value(p.unit(p.start)) for p in params)

    def score(values: Values) -> float | None:
        if tuple(values.values()) == start_key:
            return start_report.overall.f1 or 0.0
        built = candidate(values)
        if built is None:
            return None
        return scorer.report(built).overall.f1 or 0.0

    result = search(params, score, evaluations, budget_s, seed, on_step)
    best_spec = candidate(result.best)
    if best_spec is None:  # pragma: no cover - the start is valid, so the best is
        raise AerovisError("the best candidate did not load")
    tuned = with_values(raw, spec, result.best)
    tuned["name"] = f"{spec.name}-tuned"
    return TruthTuning(result, start_report, scorer.report(best_spec), params,
                       dump(tuned, header))
