"""The output folder of a batch run: made if missing, refused if it cannot take files, and
the moves that put a complete output under its name."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable
from pathlib import Path

from aerovis.errors import OutputError


def prepare_out_dir(folder: Path) -> None:
    """Create the folder if needed and prove a file can be made in it (exit 3 otherwise)."""
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"--out-dir {folder} is a file, not a folder",
                          "give a folder (it is created if missing), or remove the file")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create --out-dir {folder}: {exc.strerror}",
                          "give a folder you can write, or create it first") from None
    probe = folder / f".aerovis-write-test-{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"--out-dir {folder} is not writable: {exc.strerror}",
                          "check its permissions or free space, or write elsewhere") from None


def publish(partial: Path, final: Path) -> int:
    """Flush a complete output to disk and give it its name; its size in bytes."""
    with partial.open("rb+") as handle:
        os.fsync(handle.fileno())
    os.replace(partial, final)
    return final.stat().st_size


def join_parts(parts: Iterable[Path], target: Path) -> None:
    """Concatenate the pieces of a split video's output, in order, into `target`."""
    with target.open("wb") as out:
        for part in parts:
            with part.open("rb") as handle:
                while block := handle.read(1 << 20):
                    out.write(block)


def remove_quietly(paths: Iterable[Path]) -> None:
    for path in paths:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def output_complete(path: Path, expected_bytes: int | None) -> bool:
    """Whether a `done` output is still the file the manifest recorded: its size, and whole
    lines (a file cut short or appended to since is redone)."""
    try:
        size = path.stat().st_size
    except OSError:
        return False
    if expected_bytes is None or size != expected_bytes:
        return False
    if size == 0:
        return True
    with path.open("rb") as handle:
        handle.seek(-1, os.SEEK_END)
        return handle.read(1) == b"\n"
