"""The batch driver: from the command line's inputs to outputs, a manifest and a summary.

Order of work: check the folder, expand the inputs and refuse mistakes (nothing is written
until then), read the manifest for `--resume`, name the outputs, rewrite the manifest with the
entries kept, plan the tasks (pieces of long videos), run them on an engine and, as each input
finishes, put its output under its name and append its entry; finally rewrite the manifest.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Protocol

from aerovis.batch.chunks import auto_chunk_frames, plan_pieces
from aerovis.batch.engine import Engine, Report
from aerovis.batch.inputs import FailedInput, InputItem, expand_inputs, refuse_same_files
from aerovis.batch.manifest import ManifestEntry, ManifestWriter, read_manifest
from aerovis.batch.naming import MANIFEST_NAME, assign_names, part_name, partial_name
from aerovis.batch.outdir import (
    join_parts,
    output_complete,
    prepare_out_dir,
    publish,
    remove_quietly,
)
from aerovis.batch.settings import RunSettings
from aerovis.batch.tasks import Task, TaskOutcome
from aerovis.errors import AerovisError, UsageError
from aerovis.outputs import same_file
from aerovis.sources.video import VideoSource

#: Seconds the driver waits for engine events at a time (also how often it checks a stop).
POLL_S = 0.2


@dataclass(frozen=True)
class BatchRequest:
    """A batch run as the command line asked for it."""

    out_dir: Path
    inputs: list[str]
    settings: RunSettings
    jobs: int
    resume: bool = False
    #: Frames a piece of a long video (`--chunk-frames K`), "auto", or None: no pieces.
    chunk_frames: int | str | None = None
    engine: str = "local"
    ray_address: str | None = None
    #: The pipeline keeps state across frames (it cannot be split in pieces).
    stateful_stages: tuple[str, ...] = ()
    pipeline_name: str = ""


class BatchProgress(Protocol):
    """What the driver tells the progress display."""

    def begin(self, inputs: int, skipped: int) -> None: ...

    def frames(self, count: int) -> None: ...

    def input_finished(self, status: str) -> None: ...


@dataclass
class BatchResult:
    """What a batch run did, for the summary and the exit code."""

    entries: list[ManifestEntry] = field(default_factory=list)
    skipped: int = 0
    interrupted: bool = False
    internal_error: bool = False
    timings: dict[str, list[float]] = field(default_factory=dict)
    runner_warnings: Counter[str] = field(default_factory=Counter)
    redone_settings: int = 0

    def count(self, status: str) -> int:
        return sum(entry.status == status for entry in self.entries)


@dataclass
class _Input:
    """One input being processed: its tasks and their outcomes."""

    item: InputItem
    output: str
    size: int
    mtime: float
    tasks: list[Task] = field(default_factory=list)
    outcomes: dict[int, TaskOutcome] = field(default_factory=dict)
    reported: dict[int, int] = field(default_factory=dict)
    entry: ManifestEntry | None = None


class BatchDriver:
    """Runs one batch request; see the module's docstring for the order of work."""

    def __init__(self, request: BatchRequest, warn: Callable[[str], None],
                 info: Callable[[str], None], progress: BatchProgress,
                 make_engine: Callable[[BatchRequest], Engine]) -> None:
        self.request = request
        self.warn = warn
        self.info = info
        self.progress = progress
        self.make_engine = make_engine
        self.folder = request.out_dir
        self.manifest = ManifestWriter(self.folder / MANIFEST_NAME)
        self.result = BatchResult()
        self._inputs: list[_Input] = []
        self._by_task: dict[int, _Input] = {}
        self._next_task = 0
        self._kept: list[ManifestEntry] = []

    # preparation --------------------------------------------------------------------------
    def prepare(self) -> list[FailedInput]:
        """Everything that can refuse the run, before anything is written."""
        request = self.request
        if self.folder.exists() and not self.folder.is_dir():
            prepare_out_dir(self.folder)  # raises: it is a file
        items, failed = expand_inputs(request.inputs, self.warn)
        refuse_same_files(items)
        if request.chunk_frames is not None:
            _refuse_chunking(items, request)
        previous = (read_manifest(self.folder / MANIFEST_NAME, self.warn)
                    if request.resume and self.folder.is_dir() else {})
        self._plan_inputs(items, previous)
        self._refuse_outputs_over_inputs(items)
        prepare_out_dir(self.folder)
        return failed

    def _refuse_outputs_over_inputs(self, items: list[InputItem]) -> None:
        """An input inside --out-dir with the name of a file the run writes (a video named
        v.jsonl, or manifest.jsonl) would be deleted or overwritten: refused, before anything
        is written, as `--out` naming an input is."""
        folder = self.folder
        written = [folder / MANIFEST_NAME, folder / f".{MANIFEST_NAME}.tmp"]
        for planned in self._inputs:
            written += [folder / planned.output, folder / partial_name(planned.output)]
        for item in items:
            for path in item.paths:
                clash = next((out for out in written if same_file(out, path)), None)
                if clash is not None:
                    raise UsageError(f"input {path} is where --out-dir writes {clash.name}; "
                                     "the run would destroy it",
                                     "rename the input, or give another --out-dir")

    def _plan_inputs(self, items: list[InputItem], previous: dict[str, ManifestEntry]) -> None:
        keys = {item.key() for item in items}
        others = [entry for key, entry in previous.items() if key not in keys]
        names = assign_names(items, {k: e.output for k, e in previous.items()},
                             reserved=[e.output for e in others])
        fingerprint = self.request.settings.fingerprint()
        kept = list(others)
        for item in items:
            size, mtime = item.size_and_mtime()
            entry = previous.get(item.key())
            name = names[item.key()]
            if entry is not None and self._still_done(entry, size, mtime, fingerprint):
                kept.append(entry)
                self.result.skipped += 1
                continue
            if entry is not None and entry.status == "done" and entry.settings != fingerprint:
                self.result.redone_settings += 1
            self._inputs.append(_Input(item, name, size, mtime))
        self._kept = kept

    def _still_done(self, entry: ManifestEntry, size: int, mtime: float,
                    fingerprint: str) -> bool:
        return (entry.status == "done" and entry.size == size and entry.mtime == mtime
                and entry.settings == fingerprint
                and output_complete(self.folder / entry.output, entry.output_bytes))

    # running ------------------------------------------------------------------------------
    def run(self, failed: list[FailedInput], stop_requested: Callable[[], bool]) -> BatchResult:
        """Run the planned inputs; failed arguments get their entries at once. The engine
        starts first, so that one that cannot (Ray unreachable) leaves the manifest as it
        was."""
        engine = self.make_engine(self.request) if self._inputs else None
        try:
            self._run(engine, failed, stop_requested)
        finally:
            if engine is not None:
                engine.close()
            self._close_unfinished()
            self.manifest.rewrite(self._final_entries())
        return self.result

    def _run(self, engine: Engine | None, failed: list[FailedInput],
             stop_requested: Callable[[], bool]) -> None:
        self.manifest.rewrite(self._kept)
        if self.result.redone_settings:
            self.info(f"{self.result.redone_settings} input(s) done before are redone: the "
                      "pipeline or the options differ from the manifest's")
        fingerprint = self.request.settings.fingerprint()
        for bad in failed:
            self._finish_entry(ManifestEntry(
                path=os.path.abspath(bad.name), input=bad.name, output="", status="failed",
                size=0, mtime=0.0, error=bad.error, settings=fingerprint))
        self.progress.begin(len(self._inputs) + len(failed), self.result.skipped)
        for _ in failed:
            self.progress.input_finished("failed")
        self._plan_tasks()
        pending = [state for state in self._inputs if state.tasks]
        if engine is None or not pending:
            return
        for state in pending:
            self._clear_old_outputs(state)
            for task in state.tasks:
                engine.submit(task)
        self._drive(engine, stop_requested)

    def _plan_tasks(self) -> None:
        request = self.request
        selection = request.settings.selection
        counts: dict[int, int] = {}
        for number, state in enumerate(self._inputs):
            item = state.item
            if request.chunk_frames is None or item.kind != "video":
                continue
            try:
                counts[number] = VideoSource(item.paths[0], selection, name=item.name).frame_count
            except AerovisError as error:
                self._finish_input(state, "failed", error.one_line())
        chunk = request.chunk_frames
        if chunk == "auto":
            chunk = auto_chunk_frames([selection.count(c) for c in counts.values()],
                                      request.jobs)
            if counts:
                self.info(f"--chunk-frames auto: pieces of {chunk} frames")
        for number, state in enumerate(self._inputs):
            if state.entry is not None:  # failed while probing
                continue
            if number not in counts:
                self._add_task(state, None)
                continue
            pieces = plan_pieces(selection, counts[number], int(chunk))  # type: ignore[arg-type]
            for piece in pieces:
                self._add_task(state, piece if len(pieces) > 1 else None)

    def _add_task(self, state: _Input, piece: object) -> None:
        local = self.request.engine == "local"
        if piece is None:
            destination = self.folder / partial_name(state.output)
        else:
            destination = self.folder / part_name(state.output, piece.index)  # type: ignore[attr-defined]
        task = Task(self._next_task, state.item, piece,  # type: ignore[arg-type]
                    str(destination) if local else None)
        self._next_task += 1
        state.tasks.append(task)
        self._by_task[task.id] = state

    def _clear_old_outputs(self, state: _Input) -> None:
        """The input is redone: its old output must not outlive a failure of the new run."""
        remove_quietly([self.folder / state.output, self.folder / partial_name(state.output),
                        *self._part_paths(state)])

    def _part_paths(self, state: _Input) -> list[Path]:
        return [self.folder / part_name(state.output, t.piece.index)
                for t in state.tasks if t.piece is not None]

    def _drive(self, engine: Engine, stop_requested: Callable[[], bool]) -> None:
        stopping = False
        while engine.busy():
            for event in engine.poll(POLL_S):
                if isinstance(event, Report):
                    self._on_report(event)
                else:
                    self._on_outcome(event, engine)
            if stop_requested() and not stopping:
                stopping = True
                self.result.interrupted = True
                engine.stop()

    def _on_report(self, report: Report) -> None:
        if report.kind != "frames":
            return
        state = self._by_task.get(report.task_id)
        if state is None:
            return
        before = state.reported.get(report.task_id, 0)
        if report.value > before:
            state.reported[report.task_id] = report.value
            self.progress.frames(report.value - before)

    def _on_outcome(self, outcome: TaskOutcome, engine: Engine) -> None:
        state = self._by_task[outcome.task_id]
        self._on_report(Report(outcome.task_id, "frames", outcome.frames))
        state.outcomes[outcome.task_id] = outcome
        task = next(t for t in state.tasks if t.id == outcome.task_id)
        if outcome.lines is not None and task.destination is None:
            self._write_lines(state, task, outcome.lines)
        self.result.internal_error |= outcome.internal
        self._add_profile(outcome)
        if len(state.outcomes) == len(state.tasks):
            self._complete(state, engine)

    def _write_lines(self, state: _Input, task: Task, lines: bytes) -> None:
        """A Ray task's lines, written by the driver where a local worker would have."""
        name = (partial_name(state.output) if task.piece is None
                else part_name(state.output, task.piece.index))
        path = self.folder / name
        try:
            path.write_bytes(lines)
        except OSError as exc:
            outcome = state.outcomes[task.id]
            outcome.status = "failed"
            outcome.error = f"cannot write {path}: {exc.strerror}; free some space"

    def _add_profile(self, outcome: TaskOutcome) -> None:
        for label, calls, seconds in outcome.timings:
            total = self.result.timings.setdefault(label, [0.0, 0.0])
            total[0] += calls
            total[1] += seconds
        self.result.runner_warnings.update(outcome.runner_warnings)

    def _complete(self, state: _Input, engine: Engine) -> None:
        """Every task of the input reported: join, check, publish, record."""
        ordered = [state.outcomes[t.id] for t in state.tasks]
        for outcome in ordered:
            for warning in outcome.warnings:
                self.warn(warning)
        first_bad = next((o for o in ordered if o.status != "done"), None)
        pieces = len(state.tasks) > 1
        if first_bad is None and pieces and not _boundaries_agree(ordered):
            self.warn(f"{state.item.name}: the pieces' boundary frames differ from a decode "
                      "from the start (a file whose seeking is not exact, or that holds fewer "
                      "frames than its container counts); redoing it in one piece")
            self._redo_whole(state, engine)
            return
        partial = self.folder / partial_name(state.output)
        if pieces:
            upto = ordered.index(first_bad) + 1 if first_bad is not None else len(ordered)
            parts = self._part_paths(state)
            try:
                join_parts(parts[:upto], partial)
            except OSError as exc:
                first_bad = first_bad or TaskOutcome(-1, status="failed",
                                                     error=f"cannot join the pieces: {exc}")
            remove_quietly(parts)
        status = "done" if first_bad is None else first_bad.status
        error = None if first_bad is None else first_bad.error
        output_bytes = None
        if status == "done":
            try:
                output_bytes = publish(partial, self.folder / state.output)
            except OSError as exc:
                status, error = "failed", f"cannot write {state.output}: {exc.strerror}"
        self._finish_input(state, status, error, ordered, output_bytes)

    def _redo_whole(self, state: _Input, engine: Engine) -> None:
        remove_quietly(self._part_paths(state))
        for outcome in state.outcomes.values():
            self.progress.frames(-outcome.frames)
        state.tasks, state.outcomes, state.reported = [], {}, {}
        self._add_task(state, None)
        engine.submit(state.tasks[0])

    def _finish_input(self, state: _Input, status: str, error: str | None,
                      outcomes: list[TaskOutcome] | None = None,
                      output_bytes: int | None = None) -> None:
        outcomes = outcomes or []
        peak = max((o.peak_rss_mib for o in outcomes), default=0.0)
        entry = ManifestEntry(
            path=state.item.key(), input=state.item.name, output=state.output,
            status=status, size=state.size, mtime=state.mtime,  # type: ignore[arg-type]
            frames=sum(o.frames for o in outcomes),
            detections=sum(o.detections for o in outcomes),
            seconds=round(sum(o.seconds for o in outcomes), 3),
            cpu_seconds=round(sum(o.cpu_seconds for o in outcomes), 3) if outcomes else None,
            error=error,
            output_bytes=output_bytes, chunks=max(1, len(state.tasks)),
            settings=self.request.settings.fingerprint(),
            worker_peak_rss_mib=peak or None)
        state.entry = entry
        self._finish_entry(entry)
        self.progress.input_finished(entry.status)

    def _finish_entry(self, entry: ManifestEntry) -> None:
        self.result.entries.append(entry)
        self.manifest.append(entry)

    def _close_unfinished(self) -> None:
        """Inputs without every outcome (the run stopped): interrupted. A whole input's lines
        so far stay in its hidden partial file, never under the output's name; pieces are
        removed."""
        for state in self._inputs:
            if state.entry is not None:
                continue
            remove_quietly(self._part_paths(state))
            ordered = [state.outcomes[t.id] for t in state.tasks if t.id in state.outcomes]
            failed = next((o for o in ordered if o.status == "failed"), None)
            status = "failed" if failed and not self.result.interrupted else "interrupted"
            error = failed.error if status == "failed" and failed else (
                "the run was stopped before this input finished")
            self._finish_input(state, status, error, ordered)
            self.result.interrupted = self.result.interrupted or status == "interrupted"

    def _final_entries(self) -> list[ManifestEntry]:
        latest = {entry.path: entry for entry in [*self._kept, *self.result.entries]}
        return list(latest.values())


def _refuse_chunking(items: list[InputItem], request: BatchRequest) -> None:
    """Pieces need a video and a pipeline without state across frames."""
    images = next((item for item in items if item.kind == "images"), None)
    if images is not None:
        raise UsageError(f"--chunk-frames splits videos; {images.name} is images",
                         "drop --chunk-frames for image inputs (each input still gets a worker)")
    if request.stateful_stages:
        stages = ", ".join(request.stateful_stages)
        raise UsageError(
            f"--chunk-frames: pipeline {request.pipeline_name} keeps state from frame to frame "
            f"({stages}), so a video cannot be split without changing its records",
            "drop --chunk-frames (inputs still run in parallel with --jobs), or chunk with a "
            "pipeline without those stages (e.g. -p red-obstacle-paper)",
        )


def _boundaries_agree(outcomes: list[TaskOutcome]) -> bool:
    """Each piece's first-seen frame (the one before its range) is the previous piece's
    last frame, pixel for pixel and at the same time."""
    return all(before.tail == after.head for before, after in pairwise(outcomes))
