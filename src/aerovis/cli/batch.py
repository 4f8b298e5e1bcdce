"""`aerovis detect ... --out-dir DIR`: the command line's side of a batch run.

Turns the flags into a `BatchRequest`, picks the engine, shows one progress display for the
whole run and prints the summary; the work is in `aerovis.batch`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn

from aerovis.batch.driver import BatchDriver, BatchRequest, BatchResult
from aerovis.batch.engine import Engine
from aerovis.batch.local import LocalEngine, available_cores
from aerovis.cli.console import Messages, error, profile_table
from aerovis.errors import ExitCode, UsageError
from aerovis.pipeline.runtime import StageTiming

ENGINES = ("local", "ray")


def parse_jobs(text: str) -> int:
    """`--jobs N`: N cores busy (N one-core workers); 0 or `auto`: every core this process may
    use."""
    if text.strip().lower() == "auto":
        return available_cores()
    try:
        jobs = int(text)
    except ValueError:
        jobs = -1
    if jobs < 0:
        raise UsageError(f"--jobs must be a number of cores, 0 or more, or auto (got {text!r})",
                         "e.g. --jobs 4, or --jobs auto for every core")
    return jobs or available_cores()


def parse_chunk_frames(text: str | None) -> int | str | None:
    """`--chunk-frames K`: K frames a piece (at least 1), or `auto` (see `auto_chunk_frames`)."""
    if text is None:
        return None
    if text.strip().lower() == "auto":
        return "auto"
    try:
        frames = int(text)
    except ValueError:
        frames = 0
    if frames < 1:
        raise UsageError(f"--chunk-frames must be at least 1, or auto (got {text})",
                         "give the frames per piece, e.g. --chunk-frames 3000, or "
                         "--chunk-frames auto")
    return frames


def check_batch_options(out_dir: Path | None, jobs: str | None, resume: bool,
                        chunk_frames: str | None, engine: str,
                        ray_address: str | None) -> None:
    """Batch flags need --out-dir, and each must make sense on its own."""
    if engine not in ENGINES:
        raise UsageError(f"unknown --engine {engine!r}", "use local or ray")
    parse_chunk_frames(chunk_frames)
    if jobs is not None:
        parse_jobs(jobs)
    if out_dir is None:
        given = [flag for flag, used in (("--jobs", jobs is not None), ("--resume", resume),
                                         ("--chunk-frames", chunk_frames is not None),
                                         ("--engine", engine != "local"),
                                         ("--ray-address", ray_address is not None)) if used]
        if given:
            raise UsageError(f"{given[0]} needs --out-dir DIR (one output file per input)",
                             "add --out-dir DIR")
    if ray_address is not None and engine != "ray":
        raise UsageError("--ray-address needs --engine ray", "add --engine ray")


def refuse_with_out_dir(out: list[str], annotate: str | None) -> None:
    """--out-dir writes the outputs itself: --out and --annotate have no place in it."""
    if out:
        raise UsageError("--out-dir writes one file per input; give --out or --out-dir, "
                         "not both", "drop --out")
    if annotate is not None:
        raise UsageError("--annotate draws one run's frames and cannot be used with --out-dir",
                         "afterwards draw an input's saved lines: aerovis annotate INPUT "
                         "DIR/NAME.jsonl -o seen.mp4")


def _make_engine(request: BatchRequest) -> Engine:
    if request.engine == "ray":
        from aerovis.batch.ray_engine import RayEngine

        return RayEngine(request.settings, request.ray_address, request.jobs)
    return LocalEngine(request.settings, request.jobs)


class BatchTerminalProgress:
    """One rich bar for the whole run: inputs done of total, frames, frames/s, failures."""

    def __init__(self, console: Console) -> None:
        self._bar = Progress(
            TextColumn("inputs"), BarColumn(bar_width=None),
            TextColumn("{task.completed:.0f}/{task.total:.0f}"),
            TextColumn("{task.fields[frames]} frames"),
            TextColumn("{task.fields[fps]:.1f} frames/s"),
            TextColumn("{task.fields[failed]}"),
            console=console, transient=True, expand=True)
        self._task: TaskID | None = None
        self._frames = 0
        self._failed = 0
        self._started = time.monotonic()

    def __enter__(self) -> BatchTerminalProgress:
        self._bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._bar.stop()

    def begin(self, inputs: int, skipped: int) -> None:
        self._started = time.monotonic()
        self._task = self._bar.add_task("inputs", total=max(inputs, 1), frames=0, fps=0.0,
                                        failed="")

    def frames(self, count: int) -> None:
        self._frames += count
        self._update()

    def input_finished(self, status: str) -> None:
        self._failed += status == "failed"
        if self._task is not None:
            self._bar.advance(self._task)
        self._update()

    def _update(self) -> None:
        if self._task is None:
            return
        elapsed = time.monotonic() - self._started
        self._bar.update(self._task, frames=self._frames,
                         fps=self._frames / elapsed if elapsed > 0 else 0.0,
                         failed=f"{self._failed} failed" if self._failed else "")


class BatchPlainProgress:
    """For a log: a line at most every `interval_s`: `aerovis: progress: 3/20 inputs (1
    failed), 4120 frames, 210.3 frames/s`."""

    def __init__(self, interval_s: float) -> None:
        self._interval_s = interval_s
        self._inputs = self._done = self._failed = self._frames = 0
        self._started = self._last = time.monotonic()

    def __enter__(self) -> BatchPlainProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def begin(self, inputs: int, skipped: int) -> None:
        self._inputs = inputs
        self._started = self._last = time.monotonic()

    def frames(self, count: int) -> None:
        self._frames += count
        self._maybe_print()

    def input_finished(self, status: str) -> None:
        self._done += 1
        self._failed += status == "failed"
        self._maybe_print()

    def _maybe_print(self) -> None:
        now = time.monotonic()
        if now - self._last >= self._interval_s:
            self._last = now
            print(f"aerovis: progress: {self.line()}", file=sys.stderr, flush=True)

    def line(self) -> str:
        elapsed = time.monotonic() - self._started
        rate = self._frames / elapsed if elapsed > 0 else 0.0
        failed = f" ({self._failed} failed)" if self._failed else ""
        return (f"{self._done}/{self._inputs} inputs{failed}, {self._frames} frames, "
                f"{rate:.1f} frames/s")


class _Silent:
    def __enter__(self) -> _Silent:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def begin(self, inputs: int, skipped: int) -> None:
        pass

    def frames(self, count: int) -> None:
        pass

    def input_finished(self, status: str) -> None:
        pass


def run_batch(request: BatchRequest, messages: Messages, interval_s: float,
              stop_requested: Callable[[], bool], profile: bool) -> BatchResult:
    """Run a batch with the progress display stderr calls for; print the summary."""
    progress: BatchTerminalProgress | BatchPlainProgress | _Silent
    if messages.quiet:
        progress = _Silent()
    elif messages.wants_progress():
        progress = BatchTerminalProgress(messages.console)
    else:
        progress = BatchPlainProgress(interval_s)
    driver = BatchDriver(request, messages.warn, messages.info, progress, _make_engine)
    failed = driver.prepare()
    started = time.perf_counter()
    with progress:
        result = driver.run(failed, stop_requested)
    seconds = time.perf_counter() - started
    frames = sum(entry.frames for entry in result.entries)
    if profile and result.timings:
        timings = [StageTiming(label, int(calls), total)
                   for label, (calls, total) in result.timings.items()]
        print(profile_table(timings, frames, seconds), file=sys.stderr)
    for warning, count in result.runner_warnings.items():
        messages.warn(f"{count} frame(s): {warning}")
    _summarise(request, result, frames, seconds, messages)
    return result


def _summarise(request: BatchRequest, result: BatchResult, frames: int, seconds: float,
               messages: Messages) -> None:
    entries = result.entries
    detections = sum(entry.detections for entry in entries)
    rate = frames / seconds if seconds > 0 else 0.0
    counts = [f"{result.count(s)} {s}" for s in ("done", "failed", "interrupted")
              if result.count(s)]
    skipped = f", {result.skipped} skipped (done before)" if result.skipped else ""
    messages.info(f"{len(entries) + result.skipped} input(s): {', '.join(counts) or 'none run'}"
                  f"{skipped}; {frames} frames, {detections} detections, {seconds:.2f} s, "
                  f"{rate:.1f} frames/s; outputs and manifest.jsonl in {request.out_dir}")
    for entry in entries:
        if entry.status == "failed":
            # Most errors name their input already: do not say it twice.
            said = entry.error or ""
            named = said.startswith(f"{entry.input}:") or said.startswith(
                f"{Path(entry.input).name}:")
            error(f"failed: {said}" if named else f"failed: {entry.input}: {said}")


def batch_exit_code(result: BatchResult, interrupted_code: int) -> int:
    """130/143 when stopped, 1 after a bug in a worker, 3 when an input failed, else 0."""
    if result.interrupted:
        return interrupted_code
    if result.internal_error:
        return ExitCode.INTERNAL
    if result.count("failed"):
        return ExitCode.INPUT
    return ExitCode.OK
