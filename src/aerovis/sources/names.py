"""File names aerovis can read: valid UTF-8, or refused with a line that says so.

A POSIX file name is bytes; Python carries the bytes that are not UTF-8 as lone surrogates,
which OpenCV's C++ side cannot take (it crashes the process) and the UTF-8 JSON output
cannot write. Such names are refused as arguments and skipped, with a warning, in folders
and globs."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from aerovis.errors import InputError


def is_utf8_name(path: Path | str) -> bool:
    """Whether the path's name encodes as UTF-8 (no bytes the file system could not decode)."""
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def shown_name(path: Path | str) -> str:
    """The path for a message, undecodable bytes written as \\xNN escapes."""
    return os.fsencode(path).decode("utf-8", "backslashreplace")


def check_utf8_name(path: Path | str) -> None:
    """Raise InputError (exit 3) for a path whose name is not valid UTF-8."""
    if not is_utf8_name(path):
        raise InputError(f"{shown_name(path)}: the name is not valid UTF-8, which OpenCV "
                         "cannot open and the JSON output cannot hold",
                         "rename it to a UTF-8 name")


def utf8_named(paths: list[Path], where: str, warn: Callable[[str], None]) -> list[Path]:
    """The paths whose names are UTF-8; the others skipped with one warning."""
    skipped = [shown_name(p.name) for p in paths if not is_utf8_name(p)]
    if skipped:
        shown = ", ".join(skipped[:5]) + (" ..." if len(skipped) > 5 else "")
        warn(f"{shown_name(where)}: skipped {len(skipped)} file(s) whose names are not valid "
             f"UTF-8 (rename them to read them): {shown}")
    return [p for p in paths if is_utf8_name(p)]
