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
    """A JPEG whose image data is cut off: libjpeg would decode it partly (grey below the
    cut) with a warning of its own on stderr. It is cut when no end-of-image marker follows
    its first scan; what comes after that marker is not looked at, so a phone's motion photo
    (a video appended), a camera's trailer or padding do not make a whole picture cut. A
    file that does not start as a JPEG (a PNG named .jpg) is left to the decoder."""
    if path.suffix.lower() not in (".jpg", ".jpeg"):
        return False
    with path.open("rb") as handle:
        data = handle.read()
    if not data.startswith(b"\xff\xd8"):
        return False
    scan = _first_scan(data)
    return scan is None or data.find(b"\xff\xd9", scan) < 0


#: Markers that stand alone, with no length after them (SOI, EOI, RSTn, TEM).
_STANDALONE = frozenset({0xD8, 0xD9, *range(0xD0, 0xD8), 0x01})


def _first_scan(data: bytes) -> int | None:
    """Where the first scan's entropy-coded data starts (after its SOS header), walking the
    segments by their lengths from SOI, so an EXIF thumbnail's own end marker inside APP1 is
    skipped; None when the segments break off before a scan."""
    at = 2
    while at + 4 <= len(data):
        if data[at] != 0xFF:
            return None
        marker = data[at + 1]
        if marker == 0xFF:  # fill bytes before a marker
            at += 1
            continue
        if marker in _STANDALONE:
            at += 2
            continue
        length = int.from_bytes(data[at + 2:at + 4], "big")
        if marker == 0xDA:  # SOS
            return at + 2 + length
        at += 2 + length
    return None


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
        if unreadable and len(self.paths) == 1:  # one picture, or a folder of one
            raise InputError(f"{unreadable[0]} could not be decoded as an image (damaged, cut "
                             "off, or larger than OpenCV decodes)", "replace the file")
        if unreadable:
            shown = ", ".join(unreadable[:3]) + (" ..." if len(unreadable) > 3 else "")
            raise InputError(
                f"{len(unreadable)} image(s) in {self.name} could not be decoded: {shown}",
                "the other images were processed; replace or remove the broken files",
            )
