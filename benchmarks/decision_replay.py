"""CPU time of the decision stages alone, replayed on stored detections, and a check that two
versions of them give the same outputs.

The detection stages of `red-obstacle-track` run once per clip (cached in
benchmarks/out/replay/ as JSON lines of detections); the decision stages (`track`,
`time_to_contact`, `steering`, `events`) then replay those detections frame by frame with no
decoding and no detection, each stage timed with `time.process_time` (CPU time, so other
processes on the machine change it far less than wall time). Prints the CPU time a frame of
each stage, per clip and over all clips.

`--save NAME` writes what the decision stages produced (every field they add to each
detection, and every event) to benchmarks/out/replay/NAME/; `--compare NAME` checks the
present code's outputs against a saved run field by field: the same track ids and events at
the same frames, numbers within 1e-6 relative. Save with one version of the code, change it,
then compare. To time another version of the code on the same detections, run this script
with that version's `src` first on PYTHONPATH (e.g. `git archive main src | tar -x -C
/tmp/old`, then `PYTHONPATH=/tmp/old/src python benchmarks/decision_replay.py`).

Clips: the benchmark's swarm (10 obstacles, `tracks_events.py`), the shipped
tracks-crossing.mp4 and tracks-approach.mp4, and the approach clips of seeds 41, 301 and 401
(`ttc_accuracy.py`).

    python benchmarks/decision_replay.py [--rounds 3] [--clips swarm crossing ...]
        [--save NAME | --compare NAME | --write-golden PATH]

`--write-golden samples/golden/decision-replay.json.gz --clips swarm crossing approach
ttc-41` wrote the file the test replays (with the code before its speed-up, 2026-12-15).
"""

from __future__ import annotations

import argparse
import gzip
import importlib.util
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from aerovis.frame import Detection, Frame
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.sources.base import FrameSelection
from aerovis.sources.video import VideoSource
from aerovis.stages.base import FrameContext, Stage

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out" / "replay"
DECISION_STAGES = ("track", "time_to_contact", "steering", "events")
#: The camera's field of view given to `steering` (as tracks_events.py does), so that angles
#: are computed and compared too.
HFOV_DEG = 80.0
CLIPS = ("swarm", "crossing", "approach", "ttc-41", "ttc-301", "ttc-401")
RELATIVE_TOLERANCE = 1e-6


def _load_benchmark(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def clip_path(clip: str) -> Path:
    """The video of a clip name (rendered on first use by the benchmark that owns it)."""
    if clip == "swarm":
        return _load_benchmark("tracks_events").render_clip(300)
    if clip in ("crossing", "approach"):
        return REPO / "samples" / f"tracks-{clip}.mp4"
    if clip.startswith("ttc-"):
        return _load_benchmark("ttc_accuracy").clip_of(int(clip[4:]))[0]
    raise SystemExit(f"unknown clip {clip!r}; choose from {', '.join(CLIPS)}")


def _pipeline_stages() -> tuple[list[Stage], list[Stage]]:
    # the file in the repository, so that another version of the code (PYTHONPATH) replays
    # the same pipeline
    spec = load_pipeline_file(REPO / "pipelines" / "red-obstacle-track.yaml", hfov_deg=HFOV_DEG)
    detection = [s for s in spec.stages if s.name not in DECISION_STAGES]
    decision = [s for s in spec.stages if s.name in DECISION_STAGES]
    return detection, decision


def recorded_frames(clip: str) -> list[dict[str, Any]]:
    """The detection stages' output on every frame of the clip (computed once, cached)."""
    cache = OUT / f"{clip}.detections.jsonl"
    if cache.exists():
        return [json.loads(line) for line in cache.read_text().splitlines()]
    detection, _ = _pipeline_stages()
    from aerovis.pipeline.loader import PipelineSpec

    runner = PipelineRunner(PipelineSpec("detection", "", None, detection))
    rows = []
    for frame in VideoSource(clip_path(clip), FrameSelection()):
        detections = runner.process(frame)
        height, width = frame.image.shape[:2]
        rows.append(_plain({"frame": frame.index, "t": frame.t, "size": [width, height],
                            "detections": [[d.label, d.bbox, d.center, d.area_px, d.extra]
                                           for d in detections]}))
    OUT.mkdir(parents=True, exist_ok=True)
    cache.write_text("".join(json.dumps(row) + "\n" for row in rows))
    return rows


def replay(stages: list[Stage], rows: list[dict[str, Any]], source: str
           ) -> tuple[list[dict[str, Any]], list[float]]:
    """Run the decision stages over recorded frames: their outputs per frame (the fields they
    added to each detection, the events) and each stage's CPU seconds over the clip."""
    for stage in stages:
        stage.reset()
    sizes: dict[tuple[int, int], np.ndarray] = {}
    cpu = [0.0] * len(stages)
    outputs = []
    clock = time.process_time
    for row in rows:
        width, height = row["size"]
        image = sizes.get((width, height))
        if image is None:  # the stages read only the image's shape
            image = sizes[(width, height)] = np.broadcast_to(np.uint8(0), (height, width, 3))
        frame = Frame(source, row["frame"], row["t"], image)
        detections = [Detection(label, tuple(bbox), tuple(center), area, dict(extra))
                      for label, bbox, center, area, extra in row["detections"]]
        given = [set(d.extra) for d in detections]
        ctx = FrameContext(frame=frame, image=image, detections=detections)
        for number, stage in enumerate(stages):
            started = clock()
            stage.process(ctx)
            cpu[number] += clock() - started
        outputs.append({
            "frame": row["frame"],
            "detections": [{k: v for k, v in d.extra.items() if k not in before}
                           for d, before in zip(ctx.detections, given, strict=True)],
            "events": ctx.events,
        })
    return outputs, cpu


def _plain(value: Any) -> Any:
    """JSON-ready form of a stage output (tuples to lists, numpy scalars to Python)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def differences(expected: Any, actual: Any, where: str = "") -> list[str]:
    """Where two outputs differ: keys, lengths, non-numbers exactly, numbers within
    RELATIVE_TOLERANCE (relative to the larger magnitude, 1e-9 absolute near zero)."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        found = []
        if set(expected) != set(actual):
            found.append(f"{where}: keys {sorted(expected)} != {sorted(actual)}")
        for key in sorted(set(expected) & set(actual)):
            found += differences(expected[key], actual[key], f"{where}.{key}")
        return found
    if isinstance(expected, list) and isinstance(actual, list):
        if len(expected) != len(actual):
            return [f"{where}: {len(expected)} items != {len(actual)}"]
        found = []
        for number, (e, a) in enumerate(zip(expected, actual, strict=True)):
            found += differences(e, a, f"{where}[{number}]")
        return found
    numbers = (int, float)
    if (isinstance(expected, numbers) and isinstance(actual, numbers)
            and not isinstance(expected, bool) and not isinstance(actual, bool)):
        if isinstance(expected, int) and isinstance(actual, int):
            return [] if expected == actual else [f"{where}: {expected} != {actual}"]
        if math.isclose(expected, actual, rel_tol=RELATIVE_TOLERANCE, abs_tol=1e-9):
            return []
        return [f"{where}: {expected!r} != {actual!r}"]
    return [] if expected == actual and type(expected) is type(actual) else [
        f"{where}: {expected!r} != {actual!r}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="replays per clip (median)")
    parser.add_argument("--clips", nargs="+", default=list(CLIPS), choices=CLIPS)
    action = parser.add_mutually_exclusive_group()
    action.add_argument("--save", metavar="NAME", help="save the outputs under this name")
    action.add_argument("--compare", metavar="NAME", help="compare with outputs saved so")
    action.add_argument("--write-golden", type=Path, metavar="PATH",
                        help="write the clips' detections and outputs as a gzipped golden "
                             "file (tests/test_decision_replay.py replays it)")
    args = parser.parse_args()
    _, stages = _pipeline_stages()
    names = [stage.name for stage in stages]
    print(f"decision stages {', '.join(names)} replayed on stored detections, CPU time a "
          f"frame (median of {args.rounds} rounds), load average {os.getloadavg()[0]:.1f}")
    print(f"  {'clip':<10} {'frames':>6} {'dets/frame':>10} "
          + " ".join(f"{n:>16}" for n in names) + f" {'all':>8}")
    totals = [0.0] * len(stages)
    frames_total = 0
    failed = False
    golden: dict[str, Any] = {}
    for clip in args.clips:
        rows = recorded_frames(clip)
        per_round = []
        outputs: list[dict[str, Any]] = []
        for _ in range(args.rounds):
            outputs, cpu = replay(stages, rows, clip)
            per_round.append(cpu)
        cpu_median = [statistics.median(r[i] for r in per_round) for i in range(len(stages))]
        frames = len(rows)
        frames_total += frames
        totals = [a + b for a, b in zip(totals, cpu_median, strict=True)]
        count = sum(len(r["detections"]) for r in rows) / max(frames, 1)
        print(f"  {clip:<10} {frames:>6} {count:>10.1f} "
              + " ".join(f"{1e3 * c / frames:>13.3f} ms" for c in cpu_median)
              + f" {1e3 * sum(cpu_median) / frames:>5.3f} ms")
        plain = _plain(outputs)
        golden[clip] = {"frames": rows, "outputs": plain}
        saved = OUT / (args.save or args.compare or "") / f"{clip}.outputs.json"
        if args.save:
            saved.parent.mkdir(parents=True, exist_ok=True)
            saved.write_text(json.dumps(plain))
        elif args.compare:
            found = differences(json.loads(saved.read_text()), plain, clip)
            events = sum(len(r["events"]) for r in plain)
            if found:
                failed = True
                print(f"    DIFFERENT from {args.compare}: {len(found)} fields, first: "
                      + "; ".join(found[:5]))
            else:
                print(f"    same outputs as {args.compare} ({events} events)")
    print(f"  {'all clips':<10} {frames_total:>6} {'':>10} "
          + " ".join(f"{1e3 * c / frames_total:>13.3f} ms" for c in totals)
          + f" {1e3 * sum(totals) / frames_total:>5.3f} ms")
    if args.write_golden:
        args.write_golden.write_bytes(gzip.compress(json.dumps(golden).encode(), mtime=0))
        print(f"  wrote {args.write_golden} ({args.write_golden.stat().st_size} bytes)")
    if failed:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
