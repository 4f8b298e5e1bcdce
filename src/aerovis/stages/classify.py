"""`classify`: label each region by rules on its shape, first matching rule wins.

Inputs: contours (and polygons, for vertex rules). Outputs: contours (labelled).
Seed 001's rule: 4 or 5 vertices is a window, anything else a hole. Vertex counts alone
misread a jagged hole that happens to simplify to 5 points; `min_rectangularity` (area over
the minimum-area rectangle's) and `aspect` tighten a rule. A window whose mask took a strip
of brick or joint along its frame has a ragged outline too, but its core is a rectangle:
`open_fraction` judges the region after an opening by that share of its shorter side, which
takes off what is thinner (a broken hole's outline stays ragged at that scale).
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field, model_validator

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register

#: A core's polygon keeps vertices this far (a share of its perimeter) off its outline: the
#: `polygon` stage's default.
CORE_EPSILON = 0.02


class Rule(Params):
    label: str = Field(min_length=1, description="label given when the rule matches")
    vertices: list[int] | None = Field(
        None, min_length=2, max_length=2, description="[min, max] polygon vertices, inclusive"
    )
    min_rectangularity: float | None = Field(
        None, gt=0, le=1, description="contour area / minimum-area rectangle area, at least"
    )
    aspect: list[float] | None = Field(
        None, min_length=2, max_length=2, description="[min, max] long side / short side"
    )
    open_fraction: float | None = Field(
        None, gt=0, le=0.5,
        description="judge the region's core: its outline opened by this share of its "
        "shorter side (a strip of brick the mask took along a window's frame is thinner), "
        "its vertices counted at 2 % of its perimeter",
    )

    @model_validator(mode="after")
    def _ordered(self) -> Rule:
        for name in ("vertices", "aspect"):
            pair = getattr(self, name)
            if pair is not None and pair[0] > pair[1]:
                raise ValueError(f"{name}: [min, max] with min <= max, got {pair}")
        return self


class ClassifyParams(Params):
    rules: list[Rule] = Field(min_length=1, description="rules tried in order")
    default: str | None = Field(
        None, description="label when no rule matches (null: drop the region)"
    )


def rectangularity(blob: Blob) -> float:
    """Contour area over its minimum-area rectangle's area (1.0 for a rectangle)."""
    (_, _), (w, h), _ = cv2.minAreaRect(blob.points)
    return blob.area_px / (w * h) if w * h > 0 else 0.0


def aspect_ratio(blob: Blob) -> float:
    """Long side over short side of the minimum-area rectangle."""
    (_, _), (w, h), _ = cv2.minAreaRect(blob.points)
    short = min(w, h)
    return max(w, h) / short if short > 0 else float("inf")


def opened_core(blob: Blob, fraction: float) -> Blob | None:
    """The largest part of the region left by an opening with a square `fraction` of its
    shorter side (odd, at least 3 px), with its vertex count at `CORE_EPSILON` of its
    perimeter; None when nothing is left."""
    points = np.round(blob.points).astype(np.int32).reshape(-1, 1, 2)
    x, y, w, h = cv2.boundingRect(points)
    mask = np.zeros((h + 2, w + 2), np.uint8)
    cv2.drawContours(mask, [points], -1, 255, cv2.FILLED, offset=(1 - x, 1 - y))
    side = max(3, int(fraction * min(w, h)) | 1)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN,
                            cv2.getStructuringElement(cv2.MORPH_RECT, (side, side)))
    found, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not found:
        return None
    core = max(found, key=cv2.contourArea)
    corners = cv2.approxPolyDP(core, CORE_EPSILON * cv2.arcLength(core, True), True)
    cx, cy, cw, ch = cv2.boundingRect(core)
    return Blob(points=core, area_px=float(cv2.contourArea(core)), bbox=(cx, cy, cw, ch),
                center=(cx + cw / 2.0, cy + ch / 2.0), extra={"vertices": len(corners)})


def matches(rule: Rule, blob: Blob) -> bool:
    """Whether `blob` (or, with `open_fraction`, its core) satisfies every condition of
    `rule`."""
    if rule.open_fraction is not None:
        core = opened_core(blob, rule.open_fraction)
        if core is None:
            return False
        blob = core
    if rule.vertices is not None:
        count = blob.extra.get("vertices")
        if count is None or not rule.vertices[0] <= count <= rule.vertices[1]:
            return False
    if rule.min_rectangularity is not None and rectangularity(blob) < rule.min_rectangularity:
        return False
    return rule.aspect is None or rule.aspect[0] <= aspect_ratio(blob) <= rule.aspect[1]


@register
class Classify(Stage):
    name = "classify"
    summary = "Label regions by vertex count, rectangularity and aspect rules (first match)."
    Params = ClassifyParams
    reads = ("contours",)
    writes = ("contours",)
    concurrent = True

    def __init__(self, params: ClassifyParams, setup: StageSetup) -> None:
        super().__init__(params, setup)
        # A rule on the core counts the core's own vertices.
        self._needs_polygons = any(rule.vertices is not None and rule.open_fraction is None
                                   for rule in params.rules)

    def labels_emitted(self) -> frozenset[str]:
        p: ClassifyParams = self.params
        return frozenset({r.label for r in p.rules} | ({p.default} if p.default else set()))

    def slots_read(self) -> tuple[str, ...]:
        return ("contours", "polygons") if self._needs_polygons else ("contours",)

    def process(self, ctx: FrameContext) -> None:
        p: ClassifyParams = self.params
        kept = []
        for blob in ctx.contours:
            label = next((rule.label for rule in p.rules if matches(rule, blob)), p.default)
            if label is not None:
                blob.label = label
                kept.append(blob)
        ctx.contours = kept
