"""Errors a user can cause, each carrying the exit code the command line documents.

Every message is one line: what is wrong, then how to fix it. The CLI prints it without a
traceback; anything else escaping the library is an internal error (exit 1).
"""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """Exit codes of every `aerovis` command (documented in the README)."""

    OK = 0
    INTERNAL = 1
    USAGE = 2
    INPUT = 3
    #: An output could not be written (full disk, no permission): the same code as an input.
    OUTPUT = 3
    STREAM = 4
    GATE = 5
    INTERRUPTED = 130
    TERMINATED = 143  # 128 + SIGTERM, the shell's convention for a terminated process


class AerovisError(Exception):
    """Base of the errors a user can cause; `exit_code` is what the CLI returns."""

    exit_code: ExitCode = ExitCode.INTERNAL

    def __init__(self, message: str, hint: str | None = None) -> None:
        self.message = message
        self.hint = hint
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The message and its remedy on a single line."""
        text = " ".join(self.message.split())
        if self.hint:
            text += f"; {' '.join(self.hint.split())}"
        return text


class UsageError(AerovisError):
    """A command-line option or argument is invalid (exit 2)."""

    exit_code = ExitCode.USAGE


class PipelineError(AerovisError):
    """A pipeline file is missing, malformed or inconsistent (exit 2)."""

    exit_code = ExitCode.USAGE


class InputError(AerovisError):
    """An input could not be opened or read (exit 3)."""

    exit_code = ExitCode.INPUT


class OutputError(AerovisError):
    """An output could not be opened or written, e.g. a full disk or a missing serial device
    (exit 3)."""

    exit_code = ExitCode.OUTPUT


class CalibrationError(AerovisError):
    """A calibration file is missing, malformed or does not fit the frames (exit 2)."""

    exit_code = ExitCode.USAGE


class StreamError(AerovisError):
    """A live stream never started, or was lost and did not come back (exit 4)."""

    exit_code = ExitCode.STREAM


def not_utf8(exc: UnicodeDecodeError) -> str:
    """Why a file is not UTF-8 text, in words: `not UTF-8 text (byte 0xe9 at offset 20)`."""
    byte = exc.object[exc.start:exc.start + 1]
    shown = f"0x{byte.hex()}" if byte else "a cut-off character"
    return f"not UTF-8 text ({shown} at offset {exc.start})"
