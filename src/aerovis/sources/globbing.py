"""Expand an input pattern (`flight-*/*.jpg`, `**/*.mp4`) into the images and videos it names.

`aerovis detect` and the batch driver both take quoted patterns; they must agree on what a
pattern matches, in which order, and what they say about files that are neither.
"""

from __future__ import annotations

import glob
from collections.abc import Callable
from pathlib import Path

from aerovis.errors import InputError
from aerovis.sources.images import is_image_path, natural_key
from aerovis.sources.names import utf8_named
from aerovis.sources.video import is_video_path


def glob_media(pattern: str, warn: Callable[[str], None]) -> tuple[list[Path], list[Path]]:
    """The (images, videos) a pattern matches, each in natural order; files of other kinds are
    skipped with one warning; no match at all, or nothing readable, is an `InputError`."""
    matches = sorted((Path(m) for m in glob.glob(pattern, recursive=True) if Path(m).is_file()),
                     key=natural_key)
    if not matches:
        raise InputError(f"no files match {pattern!r}", "check the pattern (quote it)")
    matches = utf8_named(matches, pattern, warn)
    images = [p for p in matches if is_image_path(p)]
    videos = [p for p in matches if is_video_path(p)]
    skipped = [p.name for p in matches if not is_image_path(p) and not is_video_path(p)]
    if skipped:
        shown = ", ".join(skipped[:5]) + (" ..." if len(skipped) > 5 else "")
        warn(f"{pattern}: skipped {len(skipped)} file(s) that are neither images nor videos: "
             f"{shown}")
    if not images and not videos:
        raise InputError(f"no images or videos match {pattern!r}", "check the pattern")
    return images, videos
