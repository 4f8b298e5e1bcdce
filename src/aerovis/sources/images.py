"""Still images: one file, a folder (natural order), or a glob's matches, as one sequence."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from aerovis.errors import InputError
from aerovis.frame import Frame
from aerovis.sources.base import FrameSelection
from aerovis.sources.names import check_utf8_name

IMAGE_SUFFIXES = frozenset(
    {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".jp2", ".pgm", ".ppm", ".pnm"}
)


def is_image_path(path: Path) -> bool:
    """Whether the file name says it is an image OpenCV can decode."""
    return path.suffix.lower() in IMAGE_SUFFIXES


def looks_truncated(path: Path) -> bool:
    """A JPEG whose end-of-image marker is missing: libjpeg would decode it partly (grey
    below the cut) with a warning of its own on stderr."""
    if path.suffix.lower() not in (".jpg", ".jpeg"):
        return False
    with path.open("rb") as handle:
        handle.seek(0, 2)
        size = handle.tell()
        handle.seek(max(0, size - 64))
        tail = handle.read().rstrip(b"\x00\r\n ")
    return not tail.endswith(b"\xff\xd9")


def read_image(path: Path) -> np.ndarray | None:
    """The image as BGR, or None when it cannot be decoded whole (or is larger than OpenCV
    decodes: its pixel limit guards against a small file that unpacks into gigabytes).
    A name that is not UTF-8 is an InputError."""
    check_utf8_name(path)
    if looks_truncated(path):
        return None
    try:
        return cv2.imread(str(path), cv2.IMREAD_COLOR)
    except cv2.error:
        return None


def natural_key(path: Path) -> list[int | str]:
    """Sort key putting `frame2.png` before `frame10.png`."""
    parts = re.split(r"(\d+)", str(path))
    return [int(part) if part.isdigit() else part.lower() for part in parts]


class ImageSequenceSource:
    """Images in a fixed order; each record's `source` is the image's own path, `frame` its
    position in the sequence, `t` null."""

    def __init__(self, name: str, paths: list[Path], selection: FrameSelection) -> None:
        self.name = name
        self.paths = paths
        self.selection = selection

    def expected_frames(self) -> int | None:
        return self.selection.count(len(self.paths))

    def __iter__(self) -> Iterator[Frame]:
        unreadable: list[str] = []
        emitted = 0
        for index, path in enumerate(self.paths):
            if self.selection.done(emitted):
                break
            if not self.selection.wants(index):
                continue
            image = read_image(path)
            if image is None:
                unreadable.append(str(path))
                continue
            yield Frame(source=str(path), index=index, t=None, image=image)
            emitted += 1
        if unreadable and len(self.paths) == 1:
            raise InputError(f"{self.name} could not be decoded as an image (damaged, cut "
                             "off, or larger than OpenCV decodes)", "replace the file")
        if unreadable:
            shown = ", ".join(unreadable[:3]) + (" ..." if len(unreadable) > 3 else "")
            raise InputError(
                f"{len(unreadable)} image(s) in {self.name} could not be decoded: {shown}",
                "the other images were processed; replace or remove the broken files",
            )
