"""`tune IMAGE --roi`: mask ranges for a marked object, in a pipeline that is then tried on it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from aerovis.errors import InputError, PipelineError
from aerovis.evaluation.matching import iou
from aerovis.frame import Detection, Frame
from aerovis.pipeline.loader import PipelineSpec
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.sources.base import FrameSelection
from aerovis.sources.images import read_image
from aerovis.sources.video import VideoSource, is_video_path
from aerovis.tuning.mask_ranges import MaskProposal, propose_mask
from aerovis.tuning.pipeline_yaml import dump, read_raw, stage_params, validate_text
from aerovis.tuning.roi import Roi


@dataclass(frozen=True)
class StillTuning:
    """The proposal, the pipeline text carrying it, and what that pipeline finds."""

    proposal: MaskProposal
    pipeline_text: str
    detections: list[Detection]
    #: The detection overlapping the ROI most, with its IoU (None: nothing overlaps).
    best: tuple[Detection, float] | None


def load_still(path: Path, frame_index: int = 0) -> Frame:
    """The image, or frame `frame_index` of a video, as a frame; InputError (exit 3) when it
    cannot be read."""
    if not path.is_file():
        raise InputError(f"no such image: {path}", "check the path")
    if is_video_path(path):
        selection = FrameSelection(start=frame_index, max_frames=1)
        for frame in VideoSource(path, selection):
            return frame
        raise InputError(f"{path} has no frame {frame_index}", "give a smaller --frame")
    image = read_image(path)
    if image is None:
        raise InputError(f"cannot decode {path} as an image",
                         "give a .png or .jpg still (save a frame of a video first)")
    return Frame(source=str(path), index=0, t=None, image=image)


def _mask_stage(spec: PipelineSpec) -> int:
    for index, stage in enumerate(spec.stages):
        if stage.name == "hsv_mask":
            return index
    raise PipelineError(
        f"pipeline {spec.name} has no hsv_mask stage to put the ranges in",
        "give --pipeline red-obstacle-paper, or a pipeline of yours with an hsv_mask stage")


def tune_still(image_path: Path, roi: Roi, spec: PipelineSpec, label: str,
               frame_index: int = 0) -> StillTuning:
    """Propose ranges on the still, write them (and `label`) into a copy of `spec`, run it."""
    frame = load_still(image_path, frame_index)
    height, width = frame.image.shape[:2]
    roi.check_inside(width, height)
    mask_index = _mask_stage(spec)
    assert spec.path is not None
    proposal = propose_mask(frame.image, roi)
    raw = read_raw(spec.path)
    stage_params(raw, mask_index)["ranges"] = [proposal.range.as_lists()]
    for index, stage in enumerate(spec.stages):
        if stage.name == "emit":
            stage_params(raw, index)["label"] = label
    raw["name"] = f"{spec.name}-tuned"
    at = f" --frame {frame_index}" if is_video_path(image_path) else ""
    header = (f"aerovis tune {image_path}{at} --roi {roi}: {spec.name} with mask ranges from the "
              f"marked object\n(pixel precision {proposal.precision:.3f}, recall "
              f"{proposal.recall:.3f} on that image)")
    text = dump(raw, header)
    tuned = validate_text(text, spec.path, spec.path.resolve().parent)
    runner = PipelineRunner(tuned)
    runner.start_source()
    detections = runner.process(frame)
    box = (roi.x, roi.y, roi.w, roi.h)
    overlaps = [(d, iou(d.bbox, box)) for d in detections]
    best = max(overlaps, key=lambda o: o[1], default=None)
    return StillTuning(proposal, text, detections, best if best and best[1] > 0 else None)
