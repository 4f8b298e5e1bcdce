"""Still images: one file, a folder (natural order), or a glob's matches, as one sequence."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import cv2

from aerovis.errors import InputError
from aerovis.frame import Frame
from aerovis.sources.base import FrameSelection

IMAGE_SUFFIXES = frozenset(
    {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".jp2", ".pgm", ".ppm", ".pnm"}
)


def is_image_path(path: Path) -> bool:
    """Whether the file name says it is an image OpenCV can decode."""
    return path.suffix.lower() in IMAGE_SUFFIXES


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
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None:
                unreadable.append(str(path))
                continue
            yield Frame(source=str(path), index=index, t=None, image=image)
            emitted += 1
        if unreadable:
            shown = ", ".join(unreadable[:3]) + (" ..." if len(unreadable) > 3 else "")
            raise InputError(
                f"{len(unreadable)} image(s) in {self.name} could not be decoded: {shown}",
                "the other images were processed; replace or remove the broken files",
            )
