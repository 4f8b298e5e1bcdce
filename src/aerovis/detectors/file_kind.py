"""Say what a file is when it is not the model it should be.

Users download model files with browsers, `wget` on a GitHub page, or `git clone` without Git
LFS: what arrives is then an HTML page, a Git LFS pointer or an empty file, and OpenCV fails
on it with C++ log lines. A short look at the first bytes names the mistake instead.
"""

from __future__ import annotations

from pathlib import Path

_HEAD_BYTES = 512


def not_a_model(path: Path, binary: bool) -> str | None:
    """What `path` is if it clearly is not a model file ("an HTML page", "a Git LFS
    pointer", "an empty file", and for a `binary` format "a text file"), else None."""
    size = path.stat().st_size
    if size == 0:
        return "an empty file"
    with path.open("rb") as handle:
        head = handle.read(_HEAD_BYTES)
    text = head.lstrip().lower()
    if head.startswith(b"version https://git-lfs"):
        return "a Git LFS pointer (fetch the real file with `git lfs pull`)"
    if text.startswith((b"<!doctype html", b"<html", b"<?xml")) or b"<html" in text[:200]:
        return "an HTML page (a download page saved instead of the file)"
    if binary and size < 100_000 and _looks_like_text(head):
        return "a text file"
    return None


def _looks_like_text(head: bytes) -> bool:
    printable = sum(32 <= b < 127 or b in b"\t\r\n" for b in head)
    return printable == len(head)
