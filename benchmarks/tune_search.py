"""Cost of one `aerovis tune --truth` candidate against a bare OpenCV loop on the same frames.

A candidate is the pipeline with some numbers changed: `tune` validates it with the loader,
runs it over every frame and scores the detections against the truth as `aerovis eval` does.
The bare loop runs seed 000's algorithm inline over the same decoded frames, scoring
nothing. Both use the sample clip's frames held in memory (the default when they fit under
`--cache-mb`); a third run holds none (`--cache-mb 0`) and decodes every frame again, which
is what frames past the cap cost. Rounds alternate; medians are reported.

    python benchmarks/tune_search.py [--rounds 3] [--stride 1]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from seed000_loop import largest_red

from aerovis.evaluation.records import read_records
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.sources.base import FrameSelection
from aerovis.sources.resolve import resolve_inputs
from aerovis.tuning.frames import MIB, FrameStore
from aerovis.tuning.params import default_params
from aerovis.tuning.pipeline_yaml import dump, read_raw, validate_text, with_values
from aerovis.tuning.truth_fit import TruthScorer

REPO = Path(__file__).resolve().parents[1]
CLIP = REPO / "samples" / "red-obstacle.mp4"
TRUTH = REPO / "samples" / "truth" / "red-obstacle.jsonl"


def bare_loop(store: FrameStore) -> int:
    """Seed 000's callback over the stored frames, inline."""
    count = 0
    for _, frame in store.frames():
        largest_red(frame.image)
        count += 1
    return count


def candidate_run(store: FrameStore) -> Callable[[], int]:
    """One tune candidate: the paper pipeline with its own numbers, loaded, run and scored."""
    spec = load_pipeline_file(resolve_pipeline("red-obstacle-paper"))
    assert spec.path is not None
    raw = read_raw(spec.path)
    values = {p.path: p.value(p.unit(p.start)) for p in default_params(spec)}
    scorer = TruthScorer(store, read_records(TRUTH, "truth"))

    def run() -> int:
        built = validate_text(dump(with_values(raw, spec, values), ""), spec.path,
                              spec.path.parent)
        return scorer.report(built).frames

    return run


def timed(work: Callable[[], int]) -> tuple[int, float]:
    started = time.perf_counter()
    frames = work()
    return frames, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--stride", type=int, default=1)
    args = parser.parse_args()
    selection = FrameSelection(stride=args.stride)

    def sources():  # type: ignore[no-untyped-def]
        return resolve_inputs([str(CLIP)], selection, lambda m: None)

    held = FrameStore(sources, 1024 * MIB)
    decoded = FrameStore(sources, 0)
    for store in (held, decoded):  # the first pass fills the cache
        for _ in store.frames():
            pass
    runs = {"bare OpenCV loop (frames in memory)": lambda: bare_loop(held),
            "tune candidate (frames in memory)": candidate_run(held),
            "tune candidate (--cache-mb 0, decoded again)": candidate_run(decoded)}
    seconds: dict[str, list[float]] = {name: [] for name in runs}
    frames = 0
    for _ in range(args.rounds):
        for name, work in runs.items():
            frames, took = timed(work)
            seconds[name].append(took)
    base = statistics.median(seconds["bare OpenCV loop (frames in memory)"])
    print(f"{frames} frames of {CLIP.name} (1280x720), {held.cached_bytes / MIB:.0f} MiB held, "
          f"median of {args.rounds} rounds")
    print(f"{'run':<46}{'s per pass':>12}{'frames/s':>10}{'ratio':>8}")
    for name, values in seconds.items():
        median = statistics.median(values)
        print(f"{name:<46}{median:>12.3f}{frames / median:>10.1f}{base / median:>8.2f}")


if __name__ == "__main__":
    main()
