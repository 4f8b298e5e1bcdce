"""Recall of the red-obstacle pipelines against the haze's level and kind.

    python benchmarks/haze_levels.py [--levels 0.3 0.45 0.55 0.65 0.75] [--seeds 901 902 903]
                                     [--kinds varied flat-gray colour gradient] [--frames 54]
                                     [--also FILE ...]

field_accuracy.py scores haze at one range of levels (0.45-0.65 of the light is airlight)
and of one kind, the field clips' own: thicker towards one side of the frame and an airlight
from bluish to warm. This benchmark renders the haze condition's scenes at each level in
`--levels`, once for each kind of samples/render_field.py's HAZE_KINDS (the varied haze, a
flat gray veil, and each of its two parts alone), so a reader can see at which level a
pipeline stops holding and which part of the haze stops it. Per level and kind and pipeline
(both red pipelines and any `--also` pipeline file): recall, false obstacles (share of frames
without the obstacle that get one) and the median centre error, scored as field_accuracy.py
scores them. Clips are rendered into a temporary
folder; the seeds default to ones no setting was chosen on.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from field_accuracy import (
    REPO,
    Score,
    load_script,
    red_pipelines,
    score_clip,
)

from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline

DEFAULT_LEVELS = (0.3, 0.45, 0.55, 0.65, 0.75)
DEFAULT_SEEDS = (901, 902, 903)


def haze_scores(level: float, kind: str, seeds: Sequence[int], frames: int,
                render_field: Any, pipelines: dict[str, str]) -> dict[str, dict[str, Any]]:
    """Each pipeline's score on the haze scenes of `seeds` at one level and kind."""
    condition = replace(render_field.CONDITION_BY_NAME["haze"], haze=(level, level))
    runners = {name: PipelineRunner(load_pipeline_file(resolve_pipeline(pipeline)))
               for name, pipeline in pipelines.items()}
    scores = {name: Score() for name in runners}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            path = Path(tmp) / f"haze-{seed}.mp4"
            truth = render_field.render_condition(path, condition, seed, frames,
                                                  preset="veryfast", haze_kind=kind)
            score_clip(path, truth, runners, scores)
    return {name: score.row() for name, score in scores.items()}


def cell(row: dict[str, Any]) -> str:
    """recall / false obstacles / centre error, as field_accuracy.py's table writes it."""
    centre = "-" if row["centre_median_px"] is None else f"{row['centre_median_px']:.1f}"
    return f"{row['recall']:.2f} / {row['false_pct']:.1f} % / {centre}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=float, nargs="+", default=list(DEFAULT_LEVELS),
                        help="haze levels (share of the light that is airlight, 0..0.9)")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(DEFAULT_SEEDS))
    parser.add_argument("--frames", type=int, default=54, help="frames per clip")
    render_field = load_script("render_field", REPO / "samples")
    parser.add_argument("--kinds", nargs="+", default=list(render_field.HAZE_KINDS),
                        choices=render_field.HAZE_KINDS)
    parser.add_argument("--also", nargs="*", type=Path, default=[],
                        help="pipeline files to score too")
    args = parser.parse_args(argv)
    pipelines = red_pipelines(args.also)
    if any(not 0.0 < level <= 0.9 for level in args.levels):
        parser.error("--levels: each in (0, 0.9]")
    print(f"haze condition, seeds {args.seeds}, {args.frames} frames a clip")
    results: dict[tuple[str, float], dict[str, dict[str, Any]]] = {}
    for kind in args.kinds:
        for level in args.levels:
            results[kind, level] = haze_scores(level, kind, args.seeds, args.frames,
                                               render_field, pipelines)
            print(f"  {kind} {level}: {json.dumps(results[kind, level])}", flush=True)
    print("\nrecall / false obstacles / centre error median px")
    header = ["pipeline", "haze kind", *(f"{level:g}" for level in args.levels)]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for pipeline in pipelines:
        for kind in args.kinds:
            cells = [cell(results[kind, level][pipeline]) for level in args.levels]
            print(f"| `{pipeline}` | {kind} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
