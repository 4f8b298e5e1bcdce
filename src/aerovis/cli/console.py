"""stderr output shared by the commands: warnings, errors, the progress bar, summaries."""

from __future__ import annotations

import os
import sys

from rich.console import Console

from aerovis.cli.progress import TerminalProgress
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


class Terminated(BaseException):
    """Raised by the SIGTERM handler; like KeyboardInterrupt, no `except Exception` stops it."""


def error(message: str) -> None:
    """Print an error as one line on stderr."""
    print(f"aerovis: error: {message}", file=sys.stderr, flush=True)


#: The frame progress bar, kept under its old name for commands that import it from here.
FrameProgress = TerminalProgress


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
                 "and concurrent stages overlapped on other threads: their times add up to more "
                 "than the wall)")
    return "\n".join(lines)
