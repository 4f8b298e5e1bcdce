"""Comparisons of re-rendered media and their detections that hold across machines.

Encoders, decoders and OpenCV's SIMD paths differ by CPU, so a re-rendered sample is never
compared byte for byte with the shipped one: pixels are compared within a tolerance, truth
within rounding, and detections within a pixel.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

#: Detection keys whose values are positions or lengths in pixels.
PIXEL_KEYS = frozenset({"bbox", "center", "radius_px", "width_px", "height_px"})
#: Detection keys whose values are rates in pixels a second, and how many px/s a track's
#: filtered velocity moves for each pixel its positions move (seen: 1.1 px/s for a centre
#: 0.11 px apart at 30 frames/s), so that rates get the tolerance positions get.
RATE_KEYS = frozenset({"velocity_px_s"})
RATE_PER_PX = 10.0
#: Detection keys whose values are positions over half the frame (-1..1), and that half
#: in pixels on the samples (1280x720: the shorter side's), so they too get `px`.
HALF_FRAME_KEYS = frozenset({"offset"})
HALF_FRAME_PX = 360.0


def assert_images_close(fresh: Path, shipped: Path, mean_levels: float = 0.5,
                        far_fraction: float = 0.002) -> None:
    """The two pictures differ by at most `mean_levels` grey levels on average, and at most
    `far_fraction` of their pixels differ by more than 24 levels (an anti-aliased edge that a
    different rounding moved by one pixel)."""
    a = cv2.imread(str(fresh), cv2.IMREAD_COLOR)
    b = cv2.imread(str(shipped), cv2.IMREAD_COLOR)
    assert a is not None and b is not None, (fresh, shipped)
    assert a.shape == b.shape, f"{fresh.name}: {a.shape} against {b.shape}"
    diff = np.abs(a.astype(np.int16) - b.astype(np.int16))
    assert float(diff.mean()) <= mean_levels, f"{fresh.name}: mean difference {diff.mean():.3f}"
    far = float((diff.max(axis=2) > 24).mean())
    assert far <= far_fraction, f"{fresh.name}: {far:.4%} of the pixels differ by more than 24"


def assert_values_close(fresh: Any, shipped: Any, abs_tol: float = 1e-3, where: str = "") -> None:
    """Equal structures, numbers equal within `abs_tol` (truth rounded on another machine)."""
    if isinstance(shipped, dict):
        assert isinstance(fresh, dict) and fresh.keys() == shipped.keys(), where
        for key in shipped:
            assert_values_close(fresh[key], shipped[key], abs_tol, f"{where}.{key}")
    elif isinstance(shipped, list):
        assert isinstance(fresh, list) and len(fresh) == len(shipped), where
        for i, (x, y) in enumerate(zip(fresh, shipped, strict=True)):
            assert_values_close(x, y, abs_tol, f"{where}[{i}]")
    elif isinstance(shipped, bool) or shipped is None or isinstance(shipped, str):
        assert fresh == shipped, f"{where}: {fresh!r} against {shipped!r}"
    else:
        assert isinstance(fresh, int | float), where
        assert math.isclose(fresh, shipped, abs_tol=abs_tol), f"{where}: {fresh} vs {shipped}"


def _numbers_close(fresh: Any, shipped: Any, key: str, px: float, rel: float) -> bool:
    if isinstance(shipped, list):
        return (isinstance(fresh, list) and len(fresh) == len(shipped)
                and all(_numbers_close(x, y, key, px, rel) for x, y in zip(fresh, shipped,
                                                                           strict=True)))
    if isinstance(shipped, bool) or not isinstance(shipped, int | float):
        return fresh == shipped
    if not isinstance(fresh, int | float) or isinstance(fresh, bool):
        return False
    if key in PIXEL_KEYS:
        return abs(fresh - shipped) <= px
    if key in RATE_KEYS:
        return abs(fresh - shipped) <= px * RATE_PER_PX
    if key in HALF_FRAME_KEYS:
        return abs(fresh - shipped) <= px / HALF_FRAME_PX
    return math.isclose(fresh, shipped, rel_tol=rel, abs_tol=1e-3)


def assert_detections_close(fresh: list[dict[str, Any]], shipped: list[dict[str, Any]],
                            px: float = 1.0, rel: float = 0.03,
                            max_frames_differing: int = 0) -> None:
    """Frame records of the same media on two machines: the same frames, and per frame the
    same labels, with positions within `px` pixels (offsets within `px` of half the frame),
    velocities within `px` x `RATE_PER_PX` px/s and other numbers within `rel`. Up to
    `max_frames_differing` frames may disagree (an object on the edge of a threshold)."""
    assert [(r["frame"], r["t"]) for r in fresh] == [(r["frame"], r["t"]) for r in shipped]
    differing = []
    for new, old in zip(fresh, shipped, strict=True):
        a, b = new["detections"], old["detections"]
        same = len(a) == len(b) and all(
            x.keys() == y.keys() and all(_numbers_close(x[k], y[k], k, px, rel) for k in y)
            for x, y in zip(a, b, strict=True))
        if not same:
            differing.append((old["frame"], a, b))
    assert len(differing) <= max_frames_differing, differing[: max_frames_differing + 1]
