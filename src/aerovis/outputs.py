"""Output paths a command may write: never one of its inputs, never the same file twice.

Every command that writes files (detect `--out`, calibrate `--out`, annotate, report) calls
`refuse_outputs_that_are_inputs` before it opens anything for writing, so a slip such as
`aerovis detect v.png --out v.png` cannot truncate the input it was about to read. Paths are
compared as files, not as text: `./v.png` and `v.png`, a symlink and its target, and two hard
links to one inode are the same file.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterable
from pathlib import Path

from aerovis.errors import OutputError, UsageError
from aerovis.sources.names import is_utf8_name, shown_name

#: The conventional name for "standard output" where a file name is expected.
STDOUT_NAME = "-"


def is_stdout(text: str) -> bool:
    """Whether an output argument means standard output (`-`)."""
    return text == STDOUT_NAME


def _identity(path: Path) -> tuple[int, int] | None:
    """(device, inode) of an existing file, following symlinks; None if it does not exist."""
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return None
    return info.st_dev, info.st_ino


def _real(path: Path) -> Path:
    """The absolute path with symlinks resolved as far as they exist."""
    return Path(os.path.realpath(path))


def same_file(first: Path, second: Path) -> bool:
    """Whether two paths name one file: the same inode if both exist, else the same real
    path (a symlink to a file not yet created still points at that file)."""
    one, two = _identity(first), _identity(second)
    if one is not None and two is not None:
        return one == two
    return _real(first) == _real(second)


def refuse_outputs_that_are_inputs(
    outputs: Iterable[tuple[str, Path]], inputs: Iterable[Path]
) -> None:
    """Raise UsageError (exit 2) if an output is one of the inputs or repeats another output.

    `outputs` pairs each path with the option that named it (`--out`), for the message.
    Call it before opening any output: checking after truncating would be too late.
    """
    inputs = list(inputs)
    seen: list[tuple[str, Path]] = []
    for option, path in outputs:
        for source in inputs:
            if same_file(path, source):
                also = "" if str(source) == str(path) else f" (it is {source})"
                raise UsageError(
                    f"{option} {path} is one of the inputs{also}; writing it would destroy it",
                    f"give {option} another file name",
                )
        for other_option, other in seen:
            if same_file(path, other):
                raise UsageError(
                    f"{option} {path} is named twice (also as {other_option} {other})",
                    "give each output once",
                )
        seen.append((option, path))


def refuse_unwritable_outputs(outputs: Iterable[tuple[str, Path]]) -> None:
    """Raise OutputError (exit 3) for an output that cannot be created: a folder, or a file
    in a folder that does not exist or cannot be written. Checked for all outputs before any
    is opened, so a run refused for its second output has not truncated its first."""
    for option, path in outputs:
        if not is_utf8_name(path):
            raise OutputError(f"cannot write {option} {shown_name(path)}: the name is not valid "
                              "UTF-8", "give a UTF-8 name")
        if path.is_dir():
            raise OutputError(f"cannot write {option} {path}: it is a folder",
                              "give a file name, e.g. det.jsonl")
        folder = path.parent if str(path.parent) else Path(".")
        if path.exists():
            if not os.access(path, os.W_OK):
                raise OutputError(f"cannot write {option} {path}: permission denied",
                                  "check the file's permissions or write elsewhere")
        elif not folder.is_dir():
            raise OutputError(f"cannot write {option} {path}: folder {folder} does not exist",
                              "create it first, or write elsewhere")
        elif not os.access(folder, os.W_OK):
            raise OutputError(f"cannot write {option} {path}: folder {folder} is not writable",
                              "check its permissions or write elsewhere")


#: Paths that name a process's open streams (/dev/stdout, /dev/fd/N, /proc/self/fd/N): written
#: as given, never resolved (a pipe's target does not exist as a file) or replaced (a stdout
#: redirected to a file would go on writing into the file renamed away). /dev/shm is a folder
#: of ordinary files and is not among them.
STREAM_PREFIXES = ("/dev/stdout", "/dev/stderr", "/dev/fd/", "/proc/")


def write_whole(path: Path, text: str) -> None:
    """Write `text` to `path` complete or not at all: to a temporary file beside the real
    target (a symlink is written through, not replaced; the target's permissions are kept),
    renamed over it when complete. A device, a FIFO or a process's stream (/dev/stdout, a
    shell's `>(...)`) is written directly, appending (a stdout redirected to a file is not
    truncated under the lines already in it): renaming over it would replace it with a file.
    OSError propagates (a full disk, a folder that cannot be written) for the caller to name."""
    if os.path.abspath(path).startswith(STREAM_PREFIXES) or _is_special(path):
        if os.path.isdir(path):
            raise IsADirectoryError(21, "Is a directory", str(path))
        with open(path, "a", encoding="utf-8") as stream:
            stream.write(text)
        return
    target = _real(path)
    partial = target.with_name(f".{target.name}.{os.getpid()}.partial")
    try:
        with open(partial, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            _sync(stream.fileno())
        if target.exists():
            os.chmod(partial, stat.S_IMODE(os.stat(target).st_mode))
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)


def _is_special(path: Path) -> bool:
    """Whether the path (symlinks followed) exists and is not a regular file."""
    try:
        return not stat.S_ISREG(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


def _sync(descriptor: int) -> None:
    """fsync, where the file system has it (some FUSE mounts answer EINVAL)."""
    try:
        os.fsync(descriptor)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP):
            raise
