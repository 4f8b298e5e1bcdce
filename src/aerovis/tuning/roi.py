"""The `--roi X,Y,W,H` box around the object in a still, checked against the image."""

from __future__ import annotations

from dataclasses import dataclass

from aerovis.errors import UsageError


@dataclass(frozen=True, slots=True)
class Roi:
    """A box in integer pixels: top-left corner, width and height."""

    x: int
    y: int
    w: int
    h: int

    @classmethod
    def parse(cls, text: str) -> Roi:
        parts = text.replace(" ", "").split(",")
        try:
            x, y, w, h = (int(p) for p in parts)
        except ValueError:
            raise UsageError(f"--roi must be X,Y,W,H in whole pixels (got {text!r})",
                             "e.g. --roi 600,320,90,70 (top-left corner, width, height)") from None
        if w <= 0 or h <= 0:
            raise UsageError(f"--roi {text} has zero size", "give a width and height >= 1")
        if x < 0 or y < 0:
            raise UsageError(f"--roi {text} starts outside the image",
                             "x and y are the top-left corner, >= 0")
        return cls(x, y, w, h)

    def check_inside(self, width: int, height: int) -> None:
        """Refuse a box reaching outside a `width` x `height` image, or covering all of it."""
        if self.x + self.w > width or self.y + self.h > height:
            raise UsageError(
                f"--roi {self} reaches outside the {width}x{height} image",
                f"keep x + w <= {width} and y + h <= {height}")
        if self.w * self.h >= width * height:
            raise UsageError(
                f"--roi {self} covers the whole image, so nothing is left to tell the object "
                "from", "draw the box tightly around the object")

    def __str__(self) -> str:
        return f"{self.x},{self.y},{self.w},{self.h}"
