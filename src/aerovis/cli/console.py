"""stderr output shared by the commands: warnings, errors, the progress bar, summaries."""

from __future__ import annotations

import os
import sys

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)

from aerovis.pipeline.runtime import StageTiming


class Messages:
    """Writes aerovis's own lines to stderr; `-q` keeps only errors."""

    def __init__(self, quiet: bool = False) -> None:
        self.quiet = quiet
        self.console = Console(stderr=True, highlight=False, soft_wrap=True)

    def warn(self, message: str) -> None:
        if not self.quiet:
            print(f"aerovis: warning: {message}", file=sys.stderr, flush=True)

    def info(self, message: str) -> None:
        if not self.quiet:
            print(f"aerovis: {message}", file=sys.stderr, flush=True)

    def wants_progress(self) -> bool:
        return not self.quiet and sys.stderr.isatty()


def silence_stdout() -> None:
    """After the reader of stdout went away (`| head`) or its disk filled up, keep Python
    from complaining at exit."""
    try:
        target = sys.stdout.fileno()
    except (OSError, ValueError):  # not a real file (captured in tests): nothing to silence
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, target)
    os.close(devnull)


def error(message: str) -> None:
    """Print an error as one line on stderr."""
    print(f"aerovis: error: {message}", file=sys.stderr, flush=True)


class FrameProgress:
    """A rich progress bar on stderr: frames done of total and frames per second."""

    def __init__(self, console: Console) -> None:
        self._bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[fps]:>6.1f} fps"),
            TimeElapsedColumn(),
            console=console,
            transient=True,
        )
        self._task: TaskID | None = None

    def __enter__(self) -> FrameProgress:
        self._bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._bar.stop()

    def start_source(self, name: str, total: int | None) -> None:
        if self._task is not None:
            self._bar.remove_task(self._task)
        self._task = self._bar.add_task(name, total=total, fps=0.0)

    def advance(self) -> None:
        if self._task is None:
            return
        task = self._bar.tasks[-1]
        elapsed = task.elapsed or 0.0
        fps = (task.completed + 1) / elapsed if elapsed > 0 else 0.0
        self._bar.update(self._task, advance=1, fps=fps)


def profile_table(timings: list[StageTiming], frames: int, wall_seconds: float) -> str:
    """Per-stage time as plain text for stderr."""
    lines = [f"{'stage':<28}{'calls':>8}{'total ms':>12}{'ms/frame':>10}{'share':>8}"]
    busy = sum(t.seconds for t in timings) or 1e-12
    for timing in timings:
        per_frame = timing.seconds * 1000 / timing.calls if timing.calls else 0.0
        lines.append(
            f"{timing.label:<28}{timing.calls:>8}{timing.seconds * 1000:>12.1f}"
            f"{per_frame:>10.3f}{timing.seconds / busy:>8.1%}"
        )
    rate = frames / wall_seconds if wall_seconds > 0 else 0.0
    lines.append(
        f"{'stages total':<28}{'':>8}{busy * 1000:>12.1f}"
        f"{(busy * 1000 / frames if frames else 0):>10.3f}"
    )
    lines.append(f"wall {wall_seconds:.2f} s for {frames} frames ({rate:.1f} frames/s, decode "
                 "overlapped on the reader thread)")
    return "\n".join(lines)
