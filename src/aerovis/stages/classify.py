"""`classify`: label each region by rules on its shape, first matching rule wins.

Inputs: contours (and polygons, for vertex rules). Outputs: contours (labelled).
Seed 001's rule: 4 or 5 vertices is a window, anything else a hole. Vertex counts alone
misread a jagged hole that happens to simplify to 5 points; `min_rectangularity` (area over
the minimum-area rectangle's) and `aspect` tighten a rule.
"""

from __future__ import annotations

import cv2
from pydantic import Field, model_validator

from aerovis.frame import Blob
from aerovis.stages.base import FrameContext, Params, Stage, StageSetup, register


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


def matches(rule: Rule, blob: Blob) -> bool:
    """Whether `blob` satisfies every condition of `rule`."""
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
        self._needs_polygons = any(rule.vertices is not None for rule in params.rules)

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
