"""One colour per label, the same in every run and on every machine.

The colour comes from a CRC of the label (not Python's salted `hash`), spread over hues by
the golden angle and kept saturated and bright enough to stand out on sky, brick and grass.
"""

from __future__ import annotations

import colorsys
import zlib

#: Labels the shipped pipelines emit get fixed, well separated colours (BGR).
_KNOWN: dict[str, tuple[int, int, int]] = {
    "obstacle": (0, 215, 255),   # amber: the obstacle itself is red
    "window": (255, 160, 0),     # azure
    "hole": (255, 0, 200),       # magenta
    "person": (60, 255, 60),     # green
}

_GOLDEN = 0.618033988749895


def label_colour(label: str) -> tuple[int, int, int]:
    """The BGR colour of `label`."""
    known = _KNOWN.get(label)
    if known is not None:
        return known
    hue = (zlib.crc32(label.encode("utf-8")) * _GOLDEN) % 1.0
    red, green, blue = colorsys.hsv_to_rgb(hue, 0.85, 1.0)
    return int(blue * 255), int(green * 255), int(red * 255)
