"""`DIR/manifest.jsonl`: one line per input of a batch run, what `--resume` trusts.

How it is written: whole, through a temporary file renamed over the old one, at the start of a
run (the entries kept from earlier runs) and at its end (one line per input, the latest);
in between, one line is appended per input as it finishes, with a single write and an fsync.
A run killed at any point therefore leaves a manifest whose lines are all whole, except at most
a last line cut short by the kill, which `--resume` ignores (with a warning). When an input has
several lines (appended, then rewritten), the last one counts.

Any other line that is not an entry makes the manifest corrupt: the run stops with one line
(exit 2) before it writes anything, so nothing is overwritten.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from aerovis.errors import OutputError, UsageError

Status = Literal["done", "failed", "interrupted"]


class ManifestEntry(BaseModel):
    """What a batch run did with one input."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    #: The input's absolute path (a glob's images: the absolute pattern), the key of an entry.
    path: str
    #: The input as it was given (the `source` of its records).
    input: str
    #: The output's file name inside the folder (a plain name: never a path out of it).
    #: Empty for an argument that named nothing readable.
    output: str = Field(pattern=r"^([^/\\]+\.jsonl)?$")
    status: Status
    #: Bytes and modification time of the input when it was read (summed and newest for images).
    size: int
    mtime: float
    frames: int = 0
    detections: int = 0
    seconds: float = 0.0
    #: CPU time its workers spent on it (every thread), seconds; over `seconds`: the cores
    #: it kept busy.
    cpu_seconds: float | None = None
    #: The one error line of a failed input, or what stopped an interrupted one.
    error: str | None = None
    #: Bytes of the complete output (a `done` output of another size is not trusted).
    output_bytes: int | None = None
    #: Pieces a long video was split into (`--chunk-frames`); 1 when it was not.
    chunks: int = 1
    #: Fingerprint of the pipeline and the options that change records (see `RunSettings`).
    settings: str = ""
    #: Peak resident memory of the worker process that finished the input, MiB.
    worker_peak_rss_mib: float | None = None

    def line(self) -> str:
        return json.dumps(self.model_dump(), ensure_ascii=False, allow_nan=False) + "\n"


def read_manifest(path: Path, warn: Callable[[str], None]) -> dict[str, ManifestEntry]:
    """The latest entry of each input in a manifest file (none if it does not exist)."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}
    except OSError as exc:
        raise OutputError(f"cannot read {path}: {exc.strerror}",
                          "check its permissions, or use another --out-dir") from None
    entries: dict[str, ManifestEntry] = {}
    lines = data.split(b"\n")
    for number, raw in enumerate(lines, start=1):
        if not raw.strip():
            continue
        last_and_cut = number == len(lines)  # no newline after it: the write was cut short
        try:
            entry = ManifestEntry.model_validate(json.loads(raw.decode("utf-8")))
        except (ValueError, ValidationError, RecursionError) as exc:
            if last_and_cut:
                warn(f"{path}: ignoring its last line, cut short (a run was killed while "
                     "writing it)")
                continue
            reason = _reason(exc)
            raise UsageError(
                f"{path} line {number} is not a manifest entry ({reason}); the manifest is "
                "corrupt and nothing was written",
                "repair or delete the line (its input is then redone), or use another --out-dir",
            ) from None
        if entry.output.startswith(".") or (entry.output and any(
                e.output == entry.output and e.path != entry.path for e in entries.values())):
            raise UsageError(
                f"{path} line {number}: output {entry.output!r} is hidden or another input's; "
                "the manifest is corrupt and nothing was written",
                "repair or delete the line (its input is then redone), or use another --out-dir")
        entries[entry.path] = entry
    return entries


def _reason(exc: Exception) -> str:
    if isinstance(exc, ValidationError):
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ())) or "line"
        return f"{where}: {first.get('msg', 'invalid')}"
    if isinstance(exc, UnicodeDecodeError):
        return "not UTF-8 text"
    if isinstance(exc, RecursionError):
        return "JSON nested too deep"
    return "not JSON"


class ManifestWriter:
    """Appends finished entries and rewrites the whole manifest atomically."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def rewrite(self, entries: Iterable[ManifestEntry]) -> None:
        """Replace the manifest with `entries`, through a temporary file and a rename."""
        temporary = self.path.with_name(f".{self.path.name}.tmp")
        text = "".join(entry.line() for entry in entries).encode("utf-8")
        try:
            with temporary.open("wb") as handle:
                handle.write(text)
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(temporary, self.path)
        except OSError as exc:
            temporary.unlink(missing_ok=True)
            raise OutputError(f"cannot write {self.path}: {exc.strerror}",
                              "free some space or check the folder's permissions") from None

    def append(self, entry: ManifestEntry) -> None:
        """Add one entry as a single write, flushed to disk."""
        data = entry.line().encode("utf-8")
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            try:
                os.write(fd, data)
                os.fsync(fd)
            finally:
                os.close(fd)
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {exc.strerror}",
                              "free some space or check the folder's permissions") from None
