"""Draw one frame record on its image: boxes or outlines, circles, tags, a banner, a legend.

Drawing is generic over the record: whatever a detection carries is shown if it has a
known meaning (`polygon`, `radius_px`, `confidence`, `track_id`, the metric fields,
`passable`) and other scalar fields are listed in the tag as `key=value`. Frame-level fields
(`proceed`, `dropped`, anything later stages add) go into the banner beside the frame index
and time. Sizes follow the image, so the text reads the same on 640x360 as on 1920x1080.

`draw_record` also returns the rectangles it painted, so a test (or a caller placing more
graphics) can tell drawn pixels from the picture.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from aerovis.annotate.colours import label_colour

Rect = tuple[int, int, int, int]  # x, y, w, h

#: Detection keys drawn as geometry or given their own place in the tag.
_SHOWN_KEYS = frozenset({
    "label", "bbox", "center", "area_px", "radius_px", "polygon", "confidence", "track_id",
    "area_m2", "width_m", "height_m", "passable",
})
#: Record keys that are not frame-level fields to show in the banner.
_RECORD_KEYS = frozenset({"source", "frame", "t", "detections"})
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_PASS_BGR = (40, 170, 40)
_BLOCKED_BGR = (40, 40, 200)
_MAX_EXTRA_CHARS = 48
#: Frames at least this tall have room for the extra fields in each tag.
_ROOMY_LINES = 540


@dataclass(frozen=True)
class Style:
    """Line widths and text size for one image size (720 lines is the reference)."""

    line_px: int
    font_scale: float
    text_px: int
    pad_px: int

    @classmethod
    def for_shape(cls, shape: tuple[int, ...]) -> Style:
        size = min(shape[0], shape[1] * 9 / 16) / 720
        return cls(line_px=max(2, round(2 * size)), font_scale=max(0.38, 0.6 * size),
                   text_px=max(1, round(1.6 * size)), pad_px=max(3, round(5 * size)))


@dataclass
class Overlay:
    """An annotated copy of a frame and the regions painted on it (clipped to the image)."""

    image: np.ndarray
    regions: list[tuple[str, Rect]] = field(default_factory=list)


def draw_record(image: np.ndarray, record: dict[str, Any]) -> Overlay:
    """A copy of `image` with the record's detections, banner and legend drawn on it."""
    canvas = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    style = Style.for_shape(canvas.shape)
    overlay = Overlay(canvas)
    detections = [d for d in record.get("detections") or [] if _has_box(d)]
    banner = _draw_banner(overlay, style, record)
    for detection in detections:
        _draw_detection(overlay, style, detection, banner_bottom=banner[1] + banner[3])
    _draw_legend(overlay, style, sorted({str(d["label"]) for d in detections}))
    return overlay


def _has_box(detection: Any) -> bool:
    bbox = detection.get("bbox") if isinstance(detection, dict) else None
    return isinstance(bbox, list) and len(bbox) == 4 and all(
        isinstance(v, int | float) for v in bbox)


def _draw_detection(overlay: Overlay, style: Style, detection: dict[str, Any],
                    banner_bottom: int) -> None:
    colour = label_colour(str(detection.get("label", "")))
    x, y, w, h = (round(v) for v in detection["bbox"])
    canvas = overlay.image
    polygon = _points(detection.get("polygon"))
    if polygon is not None:
        cv2.polylines(canvas, [polygon], True, colour, style.line_px, cv2.LINE_AA)
    else:
        cv2.rectangle(canvas, (x, y), (x + w - 1, y + h - 1), colour, style.line_px)
    half = style.line_px
    overlay.regions.append(("box", _clip((x - half, y - half, w + 2 * half, h + 2 * half),
                                         canvas.shape)))
    radius = detection.get("radius_px")
    center = detection.get("center")
    if isinstance(radius, int | float) and isinstance(center, list) and len(center) == 2:
        cx, cy, r = round(center[0]), round(center[1]), round(radius)
        cv2.circle(canvas, (cx, cy), r, colour, style.line_px, cv2.LINE_AA)
        cv2.drawMarker(canvas, (cx, cy), colour, cv2.MARKER_CROSS, 2 * style.pad_px + 4,
                       max(1, style.line_px - 1))
        span = r + style.line_px
        overlay.regions.append(("circle", _clip((cx - span, cy - span, 2 * span + 1,
                                                 2 * span + 1), canvas.shape)))
    lines = _tag_lines(detection, roomy=canvas.shape[0] >= _ROOMY_LINES)
    _draw_tag(overlay, style, lines, colour, (x, y, w, h), banner_bottom)


def _points(value: Any) -> np.ndarray | None:
    if not isinstance(value, list) or len(value) < 2:
        return None
    try:
        points = np.asarray(value, dtype=np.float64).reshape(-1, 2)
    except ValueError:
        return None
    return np.round(points).astype(np.int32).reshape(-1, 1, 2)


def _tag_lines(detection: dict[str, Any], roomy: bool
               ) -> list[tuple[str, tuple[int, int, int] | None]]:
    """The tag's text lines; a line with its own background colour (passable) says so.
    Other scalar fields are listed only on frames with room for them (`roomy`)."""
    head = str(detection.get("label", "?"))
    if detection.get("track_id") is not None:
        head += f" #{detection['track_id']}"
    if isinstance(detection.get("confidence"), int | float):
        head += f" {detection['confidence']:.2f}"
    lines: list[tuple[str, tuple[int, int, int] | None]] = [(head, None)]
    metric = []
    if isinstance(detection.get("area_m2"), int | float):
        metric.append(f"{detection['area_m2']:.2f} m2")
    width, height = detection.get("width_m"), detection.get("height_m")
    if isinstance(width, int | float) and isinstance(height, int | float):
        metric.append(f"{width:.2f}x{height:.2f} m")
    passable = detection.get("passable")
    background = None
    if isinstance(passable, bool):
        metric.append("PASS" if passable else "NO PASS")
        background = _PASS_BGR if passable else _BLOCKED_BGR
    if metric:
        lines.append(("  ".join(metric), background))
    extra = "  ".join(f"{key}={_short(value)}" for key, value in detection.items()
                      if key not in _SHOWN_KEYS and _is_scalar(value))
    if extra and roomy:
        lines.append((_cut(extra), None))
    return lines


def _is_scalar(value: Any) -> bool:
    return isinstance(value, bool | int | float | str)


def _short(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def _cut(text: str) -> str:
    return text if len(text) <= _MAX_EXTRA_CHARS else text[:_MAX_EXTRA_CHARS - 3] + "..."


def _text_size(text: str, style: Style) -> tuple[int, int, int]:
    (width, height), baseline = cv2.getTextSize(text, _FONT, style.font_scale, style.text_px)
    return width, height, baseline


def _draw_tag(overlay: Overlay, style: Style,
              lines: list[tuple[str, tuple[int, int, int] | None]],
              colour: tuple[int, int, int], box: Rect, banner_bottom: int) -> None:
    """Filled text lines above the box, or below it (or inside) where there is no room."""
    canvas = overlay.image
    sizes = [_text_size(text, style) for text, _ in lines]
    line_h = max(h + b for _, h, b in sizes) + style.pad_px
    tag_w = max(w for w, _, _ in sizes) + 2 * style.pad_px
    tag_h = line_h * len(lines) + style.pad_px // 2
    x, y, _, h = box
    image_h, image_w = canvas.shape[:2]
    left = max(0, min(x, image_w - tag_w))
    candidates = [top for top, fits in ((y - tag_h, y - tag_h >= banner_bottom),
                                        (y + h, y + h + tag_h <= image_h)) if fits]
    candidates.append(max(0, y))  # inside the box, where nothing else fits
    taken = [rect for kind, rect in overlay.regions if kind == "tag"]
    top = next((t for t in candidates
                if not any(_overlaps((left, t, tag_w, tag_h), r) for r in taken)), candidates[0])
    text_colour = _ink_for(colour)
    for row, ((text, background), (_, text_h, _)) in enumerate(zip(lines, sizes, strict=True)):
        row_top = top + row * line_h
        fill = background or colour
        ink = (255, 255, 255) if background else text_colour
        cv2.rectangle(canvas, (left, row_top), (left + tag_w - 1, row_top + line_h - 1), fill, -1)
        cv2.putText(canvas, text, (left + style.pad_px, row_top + style.pad_px // 2 + text_h + 1),
                    _FONT, style.font_scale, ink, style.text_px, cv2.LINE_AA)
    overlay.regions.append(("tag", _clip((left, top, tag_w, tag_h), canvas.shape)))


def _overlaps(a: Rect, b: Rect) -> bool:
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def _ink_for(colour: tuple[int, int, int]) -> tuple[int, int, int]:
    """Black text on light colours, white on dark ones."""
    blue, green, red = colour
    return (0, 0, 0) if 0.114 * blue + 0.587 * green + 0.299 * red > 140 else (255, 255, 255)


def _draw_banner(overlay: Overlay, style: Style, record: dict[str, Any]) -> Rect:
    """Frame index, time and frame-level fields on a darkened strip at the top left."""
    parts = [f"frame {record.get('frame', '?')}"]
    if isinstance(record.get("t"), int | float):
        parts.append(f"t {record['t']:.3f} s")
    elif isinstance(record.get("source"), str):  # a still: its file name says which
        parts.append(record["source"].replace("\\", "/").rsplit("/", 1)[-1])
    for key, value in record.items():
        if key not in _RECORD_KEYS and _is_scalar(value):
            parts.append(f"{key}: {_short(value)}")
    text = "  ".join(parts)
    width, height, baseline = _text_size(text, style)
    rect = _clip((0, 0, width + 2 * style.pad_px, height + baseline + 2 * style.pad_px),
                 overlay.image.shape)
    _darken(overlay.image, rect)
    proceed = record.get("proceed")
    ink = (80, 255, 80) if proceed is True else (255, 255, 255)
    cv2.putText(overlay.image, text, (style.pad_px, style.pad_px + height), _FONT,
                style.font_scale, ink, style.text_px, cv2.LINE_AA)
    overlay.regions.append(("banner", rect))
    return rect


def _draw_legend(overlay: Overlay, style: Style, labels: Iterable[str]) -> None:
    """A swatch and name per label in the frame, at the bottom right."""
    labels = list(labels)
    if not labels:
        return
    canvas = overlay.image
    sizes = [_text_size(label, style) for label in labels]
    line_h = max(h + b for _, h, b in sizes) + style.pad_px
    swatch = line_h - style.pad_px
    legend_w = max(w for w, _, _ in sizes) + swatch + 3 * style.pad_px
    legend_h = line_h * len(labels) + style.pad_px
    image_h, image_w = canvas.shape[:2]
    rect = _clip((image_w - legend_w, image_h - legend_h, legend_w, legend_h), canvas.shape)
    _darken(canvas, rect)
    for row, (label, (_, text_h, _)) in enumerate(zip(labels, sizes, strict=True)):
        top = rect[1] + style.pad_px + row * line_h
        left = rect[0] + style.pad_px
        cv2.rectangle(canvas, (left, top), (left + swatch, top + swatch), label_colour(label), -1)
        cv2.putText(canvas, label, (left + swatch + style.pad_px, top + text_h), _FONT,
                    style.font_scale, (255, 255, 255), style.text_px, cv2.LINE_AA)
    overlay.regions.append(("legend", rect))


def _darken(canvas: np.ndarray, rect: Rect) -> None:
    x, y, w, h = rect
    if w > 0 and h > 0:
        patch = canvas[y:y + h, x:x + w]
        patch[:] = (patch.astype(np.uint16) * 2 // 5).astype(np.uint8)


def _clip(rect: Rect, shape: tuple[int, ...]) -> Rect:
    x, y, w, h = rect
    x0, y0 = max(0, x), max(0, y)
    x1, y1 = min(shape[1], x + w), min(shape[0], y + h)
    return x0, y0, max(0, x1 - x0), max(0, y1 - y0)
