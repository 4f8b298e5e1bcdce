"""`tune IMAGE --roi`: mask ranges for a marked object, in a pipeline that is then tried on it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from aerovis.errors import InputError, PipelineError
from aerovis.evaluation.matching import iou
from aerovis.frame import Detection, Frame
from aerovis.pipeline.loader import PipelineSpec
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.sources.base import FrameSelection
from aerovis.sources.images import read_image
from aerovis.sources.video import VideoSource, is_video_path
from aerovis.stages.base import FrameContext
from aerovis.tuning.mask_ranges import HsvRange, MaskProposal, propose_mask, range_mask
from aerovis.tuning.pipeline_yaml import dump, read_raw, stage_params, validate_text
from aerovis.tuning.roi import Roi


@dataclass(frozen=True)
class StillTuning:
    """The proposal, the pipeline text carrying it, and what that pipeline finds."""

    proposal: MaskProposal
    ranges: MaskRanges
    pipeline_text: str
    detections: list[Detection]
    #: The detection overlapping the ROI most, with its IoU (None: nothing overlaps).
    best: tuple[Detection, float] | None


def load_still(path: Path, frame_index: int = 0) -> Frame:
    """The image, or frame `frame_index` of a video, as a frame; InputError (exit 3) when it
    cannot be read."""
    if path.is_dir():
        raise InputError(f"{path} is a folder: --roi marks the object on one picture",
                         f"give one image of it (e.g. {path}/frame1.png) or a video with "
                         "--frame N")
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


#: The stages whose colour ranges `tune --roi` replaces (the first one a pipeline has).
MASK_STAGES = ("hsv_mask", "hsv_hysteresis")
#: hsv_hysteresis: the proposal is the weak range (what tells the object from the rest);
#: the strong range that starts a region is its core, the same hues with saturation and
#: value floors raised to this percentile of the marked pixels inside the proposal, so
#: three quarters of the object's pixels are strong and a patch that only just passes the
#: weak range is not.
STRONG_PERCENTILE = 25.0


@dataclass(frozen=True)
class MaskRanges:
    """The ranges written into the mask stage: `strong` is the proposal; `weak` is set for
    hsv_hysteresis only."""

    stage: str
    strong: HsvRange
    weak: HsvRange | None


def _mask_stage(spec: PipelineSpec) -> int:
    for index, stage in enumerate(spec.stages):
        if stage.name in MASK_STAGES:
            return index
    raise PipelineError(
        f"pipeline {spec.name} has no hsv_mask or hsv_hysteresis stage to put the ranges in",
        "give --pipeline red-obstacle or red-obstacle-paper, or a pipeline of yours with one")


def strong_range(hsv: np.ndarray, roi: Roi, weak: HsvRange) -> HsvRange:
    """The core of a proposed range for hsv_hysteresis to start regions from (see
    STRONG_PERCENTILE); the weak range itself where no marked pixel is inside it."""
    box = hsv[roi.y:roi.y + roi.h, roi.x:roi.x + roi.w]
    inside = box[range_mask(box, weak) > 0]
    if not len(inside):
        return weak
    floors = np.percentile(inside[:, 1:], STRONG_PERCENTILE, axis=0)
    (h0, s0, v0), upper = weak.lower, weak.upper
    return HsvRange((h0, max(s0, int(floors[0])), max(v0, int(floors[1]))), upper)


#: Stages that move pixels without changing their colour: the ROI was drawn on the still as
#: it is, so they are left out when the ranges are proposed.
GEOMETRIC_STAGES = frozenset({"undistort"})


def image_seen_by(spec: PipelineSpec, index: int, frame: Frame) -> np.ndarray:
    """The colours stage `index` of `spec` receives: the frame after the stages before it that
    change colours (a light normalisation, a blur), so the ranges are proposed on the pixels
    the mask sees, at the places the ROI was drawn."""
    ctx = FrameContext(frame=frame, image=frame.image)
    for stage in spec.stages[:index]:
        if stage.name in GEOMETRIC_STAGES:
            continue
        stage.reset()
        stage.process(ctx)
    return ctx.image


def tune_still(image_path: Path, roi: Roi, spec: PipelineSpec, label: str,
               frame_index: int = 0) -> StillTuning:
    """Propose ranges on the still, write them (and `label`) into a copy of `spec`, run it."""
    frame = load_still(image_path, frame_index)
    height, width = frame.image.shape[:2]
    roi.check_inside(width, height)
    mask_index = _mask_stage(spec)
    assert spec.path is not None
    seen = image_seen_by(spec, mask_index, frame)
    proposal = propose_mask(seen, roi)
    raw = read_raw(spec.path)
    params = stage_params(raw, mask_index)
    if spec.stages[mask_index].name == "hsv_hysteresis":
        strong = strong_range(cv2.cvtColor(seen, cv2.COLOR_BGR2HSV), roi, proposal.range)
        ranges = MaskRanges("hsv_hysteresis", strong, proposal.range)
        params["strong"] = [strong.as_lists()]
        params["weak"] = [proposal.range.as_lists()]
    else:
        ranges = MaskRanges("hsv_mask", proposal.range, None)
        params["ranges"] = [proposal.range.as_lists()]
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
    return StillTuning(proposal, ranges, text, detections,
                       best if best and best[1] > 0 else None)
