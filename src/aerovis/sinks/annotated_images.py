"""Annotated images in a folder, under the names of the input images (`--annotate DIR`).

Each image is written under a temporary name and renamed, so the folder only ever holds
complete pictures. The format follows the file name (a `.jpg` stays a JPEG).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any

import cv2

from aerovis.annotate.overlay import draw_record
from aerovis.errors import OutputError
from aerovis.frame import Frame


def prepare_folder(folder: Path) -> None:
    """Create `folder` (and its parents); refuse a path that is a file or cannot be made."""
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder} is a file, not a folder",
                          "give a folder for the annotated images (it is created if missing)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create folder {folder}: {exc.strerror}",
                          "check the path and its permissions") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"folder {folder} is not writable", "pick a folder you can write")


class AnnotatedImagesSink:
    """Draws each record on its image and writes it as FOLDER/<image name>."""

    def __init__(self, folder: Path, scale: float = 1.0) -> None:
        prepare_folder(folder)
        self.folder = folder
        self._scale = scale
        self.frames = 0

    def write_frame(self, frame: Frame, record: dict[str, Any]) -> None:
        image = draw_record(frame.image, record).image
        if self._scale != 1.0:
            height, width = image.shape[:2]
            size = (max(1, round(width * self._scale)), max(1, round(height * self._scale)))
            image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        target = self.folder / Path(frame.source).name
        partial = target.with_name(f".{target.stem}.partial{target.suffix}")
        try:
            written = cv2.imwrite(str(partial), image)
            if not written:
                raise OSError(0, "OpenCV could not encode the image")
            os.replace(partial, target)
        except (OSError, cv2.error) as exc:
            with contextlib.suppress(OSError):
                partial.unlink()
            raise OutputError(f"cannot write annotated image {target}: "
                              f"{getattr(exc, 'strerror', None) or exc}",
                              "check the free space and the folder's permissions") from None
        self.frames += 1

    def close(self) -> None:
        """Nothing is held open between images."""
