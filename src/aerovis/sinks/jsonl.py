"""JSON-lines output: one record per line, written whole and flushed, so a reader (or an
interrupted run) only ever sees complete lines.

A write that fails (a full disk, a file-size limit, a closed terminal) ends the run with
OutputError (exit 3). A regular file is then cut back to its last complete line, so what was
written before stays valid JSON lines.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any, BinaryIO, TextIO

from aerovis.errors import OutputError

#: One encoder for every line: `json.dumps` with options builds a new one per call. Records
#: are trees built per frame, never circular, so the circular-reference check is skipped.
_ENCODER = json.JSONEncoder(ensure_ascii=False, allow_nan=False, check_circular=False)


def encode_record(record: dict[str, Any]) -> str:
    """One record as a single JSON line (NaN refused: the output must be valid JSON)."""
    return _ENCODER.encode(record) + "\n"


def _strerror(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


class JsonlSink:
    """Writes records to a text stream (stdout) or a file, one whole line at a time."""

    def __init__(self, stream: TextIO | None = None, name: str = "stdout",
                 file: BinaryIO | None = None) -> None:
        self._stream = stream
        #: An unbuffered file: each line is handed to the OS at once, nothing waits in a buffer.
        self._file = file
        self.name = name
        #: Bytes of complete lines written so far (where a failed file is cut back to).
        self._complete_bytes = 0
        self.lines = 0
        self.failed = False

    @classmethod
    def to_file(cls, path: Path) -> JsonlSink:
        """A sink writing (truncating) `path`."""
        if path.is_dir():
            raise OutputError(f"cannot write output file {path}: it is a folder",
                              "give a file name, e.g. --out det.jsonl")
        try:
            file = path.open("wb", buffering=0)
        except OSError as exc:
            raise OutputError(
                f"cannot write output file {path}: {_strerror(exc)}",
                "check that its folder exists and is writable",
            ) from None
        return cls(name=str(path), file=file)

    def write(self, record: dict[str, Any]) -> None:
        line = encode_record(record)
        try:
            if self._file is not None:
                data = memoryview(line.encode("utf-8"))
                while data:
                    data = data[self._file.write(data) or 0:]
            else:
                assert self._stream is not None
                self._stream.write(line)
                self._stream.flush()
        except BrokenPipeError:
            raise  # the reader went away (`| head`): the CLI ends quietly
        except OSError as exc:
            self.failed = True
            self._cut_back()
            kept = f"; the {self.lines} line(s) before it are complete" if self.lines else ""
            raise OutputError(
                f"cannot write to {self.name}: {_strerror(exc)}{kept}",
                "free some space or write elsewhere (--out FILE)",
            ) from None
        self._complete_bytes += len(line.encode("utf-8"))
        self.lines += 1

    def _cut_back(self) -> None:
        """Drop a partly written last line from a regular file (best effort)."""
        if self._file is None:
            return
        try:
            fd = self._file.fileno()
            if stat.S_ISREG(os.fstat(fd).st_mode):
                os.ftruncate(fd, self._complete_bytes)
        except (OSError, ValueError):
            pass

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
