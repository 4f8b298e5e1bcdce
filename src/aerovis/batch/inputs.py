"""The inputs of a batch run, expanded without opening any video (workers do that).

Each command-line argument becomes one or more inputs exactly as `resolve_inputs` would make
sources of it, in the same order and under the same names: a video file, an image or a folder
of images is one input, a glob gives one input per matching video and one for its images.
A path that does not exist or a glob that matches nothing is a failed input, not a stopped
run; live streams are refused (a batch needs inputs that end).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from aerovis.errors import InputError, UsageError
from aerovis.sources.globbing import glob_media
from aerovis.sources.images import is_image_path, natural_key
from aerovis.sources.names import check_utf8_name, utf8_named
from aerovis.sources.resolve import is_live_input

InputKind = Literal["video", "images"]
_GLOB_CHARS = frozenset("*?[")


@dataclass(frozen=True)
class InputItem:
    """One input of a batch: a video, or a sequence of images, named as its source is."""

    name: str
    kind: InputKind
    #: The video file, or the images in order.
    paths: tuple[Path, ...]
    #: Where its output name comes from: the file, the folder, or a glob's folder.
    origin: Path
    #: The images matched by a glob (named by the pattern, not by a path).
    from_glob: bool = False

    def key(self) -> str:
        """What identifies the input across runs (the manifest's `path`): its absolute path,
        or for a glob's images the absolute pattern."""
        return os.path.abspath(self.name if self.from_glob else self.origin)

    def size_and_mtime(self) -> tuple[int, float]:
        """Bytes and newest modification time of the files read (their sum and maximum for an
        image sequence), for `--resume` to tell a changed input."""
        size, mtime = 0, 0.0
        for path in self.paths:
            info = path.stat()
            size += info.st_size
            mtime = max(mtime, info.st_mtime)
        return size, mtime


@dataclass(frozen=True)
class FailedInput:
    """An argument that gave no input: what was given and why."""

    name: str
    error: str


def expand_inputs(
    arguments: list[str], warn: Callable[[str], None]
) -> tuple[list[InputItem], list[FailedInput]]:
    """The inputs the arguments name, and the arguments that name nothing readable."""
    items: list[InputItem] = []
    failed: list[FailedInput] = []
    for text in arguments:
        check_utf8_name(text)  # refused whole: the manifest could not name it
        if "://" in text:
            scheme = text.split("://", 1)[0]
            if is_live_input(text):
                raise UsageError(
                    f"--out-dir runs inputs that end; {text} is a live stream",
                    "run live streams without --out-dir (e.g. --out FILE)",
                )
            raise UsageError(
                f"unsupported input {text!r}: {scheme}:// is not a source aerovis reads",
                "give udp:// streams, video files, images, folders or globs",
            )
        try:
            items.extend(_expand_one(text, warn))
        except InputError as error:
            failed.append(FailedInput(text, error.one_line()))
    return items, failed


def _expand_one(text: str, warn: Callable[[str], None]) -> list[InputItem]:
    path = Path(text)
    if text == "-":
        raise UsageError("aerovis does not read video from stdin (-)",
                         "save the stream to a file, or send it to a udp:// port")
    if path.is_dir():
        return [_folder(text, path, warn)]
    if path.is_file():
        kind: InputKind = "images" if is_image_path(path) else "video"
        return [InputItem(text, kind, (path,), path)]
    if _GLOB_CHARS & set(text):
        return _glob(text, warn)
    if path.exists():
        raise InputError(f"{text} is not a regular file, a folder or a glob",
                         "give a video file, an image, a folder of images or a quoted glob")
    raise InputError(f"no such file or folder: {text}", "check the path")


def _folder(text: str, folder: Path, warn: Callable[[str], None]) -> InputItem:
    files = sorted((p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")),
                   key=natural_key)
    files = utf8_named(files, text, warn)
    images = [p for p in files if is_image_path(p)]
    skipped = [p.name for p in files if not is_image_path(p)]
    if not images:
        raise InputError(f"no images in folder {text}",
                         "point at a folder of .png, .jpg, .bmp or .tif files")
    if skipped:
        shown = ", ".join(skipped[:5]) + (" ..." if len(skipped) > 5 else "")
        warn(f"{text}: skipped {len(skipped)} file(s) that are not images: {shown}")
    return InputItem(text, "images", tuple(images), folder)


def _glob(pattern: str, warn: Callable[[str], None]) -> list[InputItem]:
    images, videos = glob_media(pattern, warn)
    items = ([InputItem(pattern, "images", tuple(images), _fixed_folder(pattern), from_glob=True)]
             if images else [])
    items.extend(InputItem(str(p), "video", (p,), p) for p in videos)
    return items


def _fixed_folder(pattern: str) -> Path:
    """The deepest folder of a glob pattern that has no glob characters (`shots/*.jpg` ->
    `shots`): the name a glob's image sequence is written under."""
    kept: list[str] = []
    for part in Path(pattern).parts:
        if _GLOB_CHARS & set(part):
            break
        kept.append(part)
    return Path(*kept) if kept else Path(".")


def refuse_same_files(items: list[InputItem]) -> None:
    """Two inputs that read the same file (a path given twice, a symlink, a file also matched
    by a glob) would race for one output and count the file twice: a usage error."""
    seen: dict[tuple[int, int], tuple[int, str]] = {}
    for position, item in enumerate(items):
        for path in item.paths:
            info = path.stat()
            identity = (info.st_dev, info.st_ino)
            other = seen.setdefault(identity, (position, item.name))
            if other[0] != position:
                same = "" if other[1] != item.name else " (given twice)"
                raise UsageError(
                    f"inputs {other[1]} and {item.name} both read the file {path}{same}",
                    "give each file once (check globs, folders and symlinks)",
                )
