"""`hsv_hysteresis`: colour regions grown from strong pixels into weaker ones.

Inputs: image. Outputs: mask.
One HSV band forces a choice: tight enough to refuse orange and skin, it loses an obstacle's
shaded, blurred or noisy edge; loose enough to keep that edge, it takes in the clutter. Here
a pixel inside the `strong` ranges starts a region, and the region takes every connected
pixel inside the looser `weak` ranges (Canny's hysteresis, on colour). A region with fewer
than `min_strong_px` strong pixels, or whose strong pixels are less than `min_strong_share`
of it, is dropped: a patch of brick, wood or skin with a few noisy red pixels is mostly weak,
an obstacle mostly strong, at any distance. Under haze (the `transmission` normalize_light
estimated) `haze_strong_share` asks for more: dehazing stretched the noise with the colours.
`max_grow_px` bounds how far a region grows from its strong pixels: a blurred or shaded edge
is a few pixels wide, and an obstacle on a brown floor must not take the floor in.

For speed the weak pixels are only looked for around the strong ones (the box of all strong
pixels, grown by `max_grow_px`), and the hue is computed with red and blue swapped, which
moves red from the wrap at 0/179 to 120: each set of ranges is then one contiguous band.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register
from aerovis.stages.color import HUE_MAX, HsvRange, split_wrapping

Span = tuple[np.ndarray, np.ndarray]


class HsvHysteresisParams(Params):
    strong: list[HsvRange] = Field(
        min_length=1,
        description="[[H, S, V] lower, [H, S, V] upper] ranges that start a region (OR-ed); "
        "H 0..179, lower H > upper H wraps through 0",
    )
    weak: list[HsvRange] = Field(
        min_length=1, description="looser ranges a region grows into from its strong pixels"
    )
    min_strong_px: int = Field(
        1, ge=1, description="a region needs at least this many strong pixels, px"
    )
    max_grow_px: int | None = Field(
        None, ge=1, le=64,
        description="weak pixels join only within this distance of a strong one, px "
        "(null: no limit)",
    )
    min_strong_share: float = Field(
        0.0, ge=0, le=1, description="a region needs at least this share of strong pixels"
    )
    haze_strong_share: float | None = Field(
        None, ge=0, le=1,
        description="under haze the share of strong pixels a region needs rises from "
        "min_strong_share towards this, reached at transmission 0.5 or less (from "
        "normalize_light); null: min_strong_share in every frame",
    )


#: Transmission at and below which `haze_strong_share` applies in full.
HAZE_FULL_TRANSMISSION = 0.5


def strong_share_needed(p: HsvHysteresisParams, transmission: float | None) -> float:
    """The share of strong pixels a region needs in a frame of this transmission: dehazing
    stretches the noise with the colours, so a patch of brick or skin gets scattered strong
    pixels among weak ones, while a painted surface stays strong nearly all over."""
    if p.haze_strong_share is None or transmission is None or transmission >= 1.0:
        return p.min_strong_share
    ramp = min(1.0, (1.0 - transmission) / (1.0 - HAZE_FULL_TRANSMISSION))
    return p.min_strong_share + (p.haze_strong_share - p.min_strong_share) * ramp


def swapped_spans(ranges: list[list[list[int]]]) -> list[Span]:
    """The ranges as contiguous bands of the hue of the image with red and blue swapped
    (hue h becomes (120 - h) mod 180)."""
    spans: list[Span] = []
    for lower, upper in ranges:
        for lo, hi in split_wrapping(lower, upper):
            a, b = (120 - int(hi[0])) % 180, (120 - int(lo[0])) % 180
            pieces = [(a, b)] if a <= b else [(a, HUE_MAX), (0, b)]
            for h0, h1 in pieces:
                spans.append((np.array([h0, lo[1], lo[2]], np.uint8),
                              np.array([h1, hi[1], hi[2]], np.uint8)))
    return _merged(spans)


def _merged(spans: list[Span]) -> list[Span]:
    """Join spans that touch in hue and share saturation and value bounds."""
    ordered = sorted(spans, key=lambda s: (tuple(s[0][1:]), tuple(s[1][1:]), int(s[0][0])))
    out: list[Span] = []
    for lo, hi in ordered:
        if out and np.array_equal(out[-1][0][1:], lo[1:]) and np.array_equal(
                out[-1][1][1:], hi[1:]) and int(lo[0]) <= int(out[-1][1][0]) + 1:
            out[-1][1][0] = max(out[-1][1][0], hi[0])
        else:
            out.append((lo.copy(), hi.copy()))
    return out


def ranges_mask(hsv: np.ndarray, spans: list[Span]) -> np.ndarray:
    """The pixels inside any of the spans (binary, 0 or 255)."""
    mask = cv2.inRange(hsv, spans[0][0], spans[0][1])
    for lower, upper in spans[1:]:
        cv2.bitwise_or(mask, cv2.inRange(hsv, lower, upper), dst=mask)
    return mask


def grow_regions(strong: np.ndarray, weak: np.ndarray, min_strong_px: int,
                 min_strong_share: float = 0.0, max_grow_px: int | None = None) -> np.ndarray:
    """The 8-connected regions of `weak | strong` holding at least `min_strong_px` strong
    pixels and at least `min_strong_share` of strong pixels; with `max_grow_px`, only weak
    pixels that close to a strong one count.

    Regions are counted inside their own boxes, so the cost follows the candidates, not
    the frame."""
    mask = np.zeros_like(strong)
    if not cv2.countNonZero(strong):
        return mask
    if max_grow_px is not None:
        size = 2 * max_grow_px + 1
        reach = cv2.dilate(strong, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))
        weak = cv2.bitwise_and(weak, reach)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        cv2.bitwise_or(weak, strong), connectivity=8)
    for label in range(1, count):
        x, y, w, h, area = (int(v) for v in stats[label])
        if area < min_strong_px:
            continue
        inside = labels[y:y + h, x:x + w] == label
        strong_px = cv2.countNonZero(strong[y:y + h, x:x + w] & inside.view(np.uint8))
        if strong_px >= min_strong_px and strong_px >= min_strong_share * area:
            mask[y:y + h, x:x + w][inside] = 255
    return mask


def _search_box(strong: np.ndarray, margin: int) -> tuple[slice, slice]:
    """Rows and columns holding every strong pixel, grown by margin (clipped to the frame)."""
    x, y, w, h = cv2.boundingRect(strong)
    rows = slice(max(0, y - margin), min(strong.shape[0], y + h + margin))
    cols = slice(max(0, x - margin), min(strong.shape[1], x + w + margin))
    return rows, cols


@register
class HsvHysteresis(Stage):
    name = "hsv_hysteresis"
    summary = "Colour mask grown from pixels in strong HSV ranges into connected weak ones."
    Params = HsvHysteresisParams
    reads = ("image",)
    writes = ("mask",)
    concurrent = True

    def __init__(self, params: HsvHysteresisParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        self._strong = swapped_spans(params.strong)
        self._weak = swapped_spans(params.weak)

    def slots_read(self) -> tuple[str, ...]:
        hazy = self.params.haze_strong_share is not None
        return (*self.reads, "transmission") if hazy else self.reads

    def process(self, ctx: FrameContext) -> None:
        p: HsvHysteresisParams = self.params
        # Red and blue swapped: red's hue band no longer wraps, one inRange per set.
        hsv = cv2.cvtColor(ctx.image, cv2.COLOR_RGB2HSV)
        strong = ranges_mask(hsv, self._strong)
        mask = np.zeros_like(strong)
        if cv2.countNonZero(strong):
            rows, cols = _search_box(strong, (p.max_grow_px or 0) + 1)
            weak = ranges_mask(hsv[rows, cols], self._weak)
            share = strong_share_needed(p, ctx.transmission)
            mask[rows, cols] = grow_regions(strong[rows, cols], weak, p.min_strong_px,
                                            share, p.max_grow_px)
        ctx.mask = mask
