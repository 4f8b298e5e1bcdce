"""`aerovis tune`: mask ranges from a marked object, or parameters searched against truth."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from aerovis.cli.console import Messages
from aerovis.errors import UsageError
from aerovis.evaluation.metrics import LabelScore
from aerovis.evaluation.records import read_records
from aerovis.outputs import refuse_outputs_that_are_inputs, refuse_unwritable_outputs
from aerovis.pipeline.loader import PipelineSpec, load_pipeline_file
from aerovis.pipeline.shipped import DEFAULT_PIPELINE, resolve_pipeline
from aerovis.sources.base import FrameSelection
from aerovis.sources.resolve import resolve_inputs
from aerovis.tuning.frames import MIB, FrameStore
from aerovis.tuning.mask_ranges import HsvRange
from aerovis.tuning.params import select_params
from aerovis.tuning.pipeline_yaml import write_pipeline
from aerovis.tuning.roi import Roi
from aerovis.tuning.still import StillTuning, tune_still
from aerovis.tuning.truth_fit import TruthScorer, TruthTuning, tune_on_truth


def tune(
    inputs: list[str] = typer.Argument(
        ..., metavar="INPUT",
        help="With --roi: one still image (or a video and --frame). With --truth: videos, "
        "images, folders or globs.",
    ),
    roi: str | None = typer.Option(
        None, "--roi", help="X,Y,W,H box around the object in the image: propose mask ranges."
    ),
    truth: Path | None = typer.Option(
        None, "--truth", help="Truth records of INPUT: search parameters for the best F1."
    ),
    pipeline: str = typer.Option(
        DEFAULT_PIPELINE, "--pipeline", "-p", help="The pipeline to start from (name or file)."
    ),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write the tuned pipeline here."),
    label: str = typer.Option("obstacle", "--label", help="--roi: label of the detections."),
    frame: int = typer.Option(
        0, "--frame", min=0, help="--roi on a video: the frame the box was drawn on."
    ),
    params: list[str] = typer.Option(
        [], "--param", help="--truth: a parameter (or all under a path) to search, e.g. "
        "enclosing_circle.min_radius_px; repeatable [default: mask and size parameters].",
    ),
    budget_s: float = typer.Option(120.0, "--budget-s", help="--truth: stop after S seconds."),
    evaluations: int = typer.Option(
        300, "--evals", min=1, help="--truth: stop after N pipeline runs (reproducible)."
    ),
    seed: int = typer.Option(0, "--seed", min=0, help="--truth: seed of the search."),
    stride: int = typer.Option(1, "--stride", min=1, help="--truth: use every N-th frame."),
    cache_mb: int = typer.Option(
        256, "--cache-mb", min=0, help="--truth: decoded frames kept in memory, MiB; the rest "
        "are decoded again for every run.",
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Adapt a pipeline to your footage.

    `--roi`: propose HSV mask ranges from the object's pixels against the rest of the image,
    print them with the pixel precision and recall they reach, and write --pipeline with them.
    `--truth`: search the pipeline's numeric parameters for the best F1 on INPUT, seeded and
    deterministic for a given --evals; print the start and best scores.
    """
    if (roi is None) == (truth is None):
        raise UsageError("give --roi X,Y,W,H (mask ranges from a still) or --truth FILE "
                         "(search against truth), not both or neither",
                         "see `aerovis tune --help`")
    spec = load_pipeline_file(resolve_pipeline(pipeline))
    if out is not None:
        _refuse_bad_out(out, [Path(i) for i in inputs], truth, spec)
    if roi is not None:
        if len(inputs) != 1:
            raise UsageError("--roi takes one image", "give the still the box was drawn on")
        result = tune_still(Path(inputs[0]), Roi.parse(roi), spec, label, frame)
        if out is not None:
            write_pipeline(result.pipeline_text, out, _base_dir(spec))
        _print_still(result, out, label)
        return
    assert truth is not None
    if not budget_s > 0:
        raise UsageError(f"--budget-s must be > 0 (got {budget_s:g})", "e.g. --budget-s 120")
    if any(i.startswith("udp://") for i in inputs):
        raise UsageError("tune needs recorded input, not a live stream",
                         "record the flight to a file first")
    searched = select_params(spec, params)
    expected = read_records(truth, "truth")
    messages = Messages(quiet)
    selection = FrameSelection(stride=stride)
    resolve_inputs(inputs, selection, messages.warn)  # refuse bad paths before any run
    store = FrameStore(lambda: resolve_inputs(inputs, selection, lambda m: None),
                       cache_mb * MIB)
    header = (f"aerovis tune {' '.join(inputs)} --truth {truth} --pipeline {pipeline} "
              f"--seed {seed}: {spec.name} tuned for F1")
    scorer = TruthScorer(store, expected)
    bar = _search_bar() if messages.wants_progress() else None
    total = evaluations

    def on_step(done: int, best: float) -> None:
        if bar is not None:
            bar.update(task, completed=done, best=best)

    if bar is not None:
        bar.start()
        task = bar.add_task("tuning", total=total, best=0.0)
    try:
        result = tune_on_truth(spec, searched, scorer, evaluations, budget_s, seed, header,
                               on_step)
    finally:
        if bar is not None:
            bar.stop()
    if out is not None:
        write_pipeline(result.pipeline_text, out, _base_dir(spec))
    _print_truth(result, store, out)


def _refuse_bad_out(out: Path, inputs: list[Path], truth: Path | None,
                    spec: PipelineSpec) -> None:
    """Refuse, before any work, an --out that is an input, the truth or the pipeline read
    (writing it would destroy it), or that cannot be written."""
    read = [*inputs, *([truth] if truth is not None else []),
            *([spec.path] if spec.path is not None else [])]
    refuse_outputs_that_are_inputs([("--out", out)], read)
    refuse_unwritable_outputs([("--out", out)])


def _base_dir(spec: PipelineSpec) -> Path:
    assert spec.path is not None
    return spec.path.resolve().parent


def _search_bar() -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("best F1 {task.fields[best]:.3f}"), TimeElapsedColumn(),
                    console=Console(stderr=True), transient=True)


def _shown(rng: HsvRange) -> str:
    wraps = " (hue wraps through 0)" if rng.lower[0] > rng.upper[0] else ""
    return f"[{list(rng.lower)}, {list(rng.upper)}]{wraps}"


def _print_still(result: StillTuning, out: Path | None, label: str) -> None:
    ranges = result.ranges
    if ranges.weak is None:
        print(f"hsv_mask range: {_shown(ranges.strong)}")
    else:
        print(f"hsv_hysteresis strong range: {_shown(ranges.strong)}, weak range: "
              f"{_shown(ranges.weak)}")
    print(f"pixel precision {result.proposal.precision:.3f}, recall "
          f"{result.proposal.recall:.3f} (every ROI pixel counted as the object's)")
    if result.best is None:
        print(f"the pipeline finds no {label} overlapping the ROI "
              f"({len(result.detections)} detection(s) elsewhere)")
    else:
        found, overlap = result.best
        print(f"the pipeline finds {found.label} at bbox {list(found.bbox)} "
              f"(IoU {overlap:.2f} with the ROI), {len(result.detections)} detection(s) in all")
    print(f"wrote {out}" if out else "pass --out FILE to write the pipeline with this range")
    sys.stdout.flush()


def _scores(row: LabelScore) -> str:
    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"
    return f"F1 {f(row.f1)} (precision {f(row.precision)}, recall {f(row.recall)})"


def _print_truth(result: TruthTuning, store: FrameStore, out: Path | None) -> None:
    search = result.result
    print(f"start {_scores(result.start_report.overall)}")
    print(f"best  {_scores(result.best_report.overall)} after {search.evaluations} "
          f"evaluation(s), {search.seconds:.1f} s (stopped by {search.stopped_by}; "
          f"{search.invalid} invalid candidate(s))")
    changed = [(p, search.start[p.path], search.best[p.path]) for p in result.params
               if search.start[p.path] != search.best[p.path]]
    for param, before, after in changed:
        print(f"  {param.name}: {before} -> {after}")
    if not changed:
        print("  no parameter changed")
    print(f"frames: {store.total_frames}, {store.cached_frames} held in memory "
          f"({store.cached_bytes / MIB:.0f} MiB of --cache-mb {store.cap_bytes // MIB})")
    print(f"wrote {out}" if out else "pass --out FILE to write the tuned pipeline")
    sys.stdout.flush()
