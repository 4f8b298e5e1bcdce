"""`emit`: turn the surviving regions into labelled detections for the output.

Inputs: contours. Outputs: detections.
A region that an earlier stage labelled keeps its label; the others get `label`.
"""

from __future__ import annotations

from pydantic import Field

from aerovis.frame import Detection
from aerovis.stages.base import FrameContext, Params, Stage, register


class EmitParams(Params):
    label: str = Field("object", min_length=1, description="label of unlabelled regions")


@register
class Emit(Stage):
    name = "emit"
    summary = "Write the remaining regions as labelled detections."
    Params = EmitParams
    reads = ("contours",)
    writes = ("detections",)
    concurrent = True

    def labels_emitted(self) -> frozenset[str]:
        return frozenset({self.params.label})

    def process(self, ctx: FrameContext) -> None:
        label = self.params.label
        ctx.detections.extend(
            Detection(
                label=blob.label or label,
                bbox=blob.bbox,
                center=blob.center,
                area_px=blob.area_px,
                extra=blob.extra,
            )
            for blob in ctx.contours
        )
