"""Pair detection records with truth records: sources by the ending of their paths, then frames.

A run names a source as it was given (`samples/red-obstacle.mp4`, `/data/flight3/img_0007.png`)
and a truth file as it was written (`red-obstacle.mp4`, `flight3/img_0007.png`). Two names
correspond when the path components of the shorter are the last components of the longer, so
a truth file works from any folder. Anything that does not line up is an error, never a silent
zero: a detection source with no truth, a truth source or frame the detections lack (unless
`subset`), or a frame the truth lacks. A still image's frame index is its position in the
folder or glob it was read from, so for a source that is one image on both sides the index is
not compared.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from aerovis.errors import UsageError
from aerovis.evaluation.records import Record
from aerovis.sources.images import is_image_path


class CorrespondenceError(UsageError):
    """Detections and truth do not describe the same sources and frames (exit 2)."""


@dataclass(frozen=True, slots=True)
class FramePair:
    """The truth and the detections of one frame."""

    source: str
    frame: int
    truth: Record
    detected: Record


def path_parts(name: str) -> tuple[str, ...]:
    """A source name's path components, separators of either kind, `.` dropped."""
    return tuple(p for p in name.replace("\\", "/").split("/") if p not in ("", "."))


def common_ending(a: str, b: str) -> int:
    """How many trailing components two names share when one ends the other, else 0."""
    pa, pb = path_parts(a), path_parts(b)
    shorter = min(len(pa), len(pb))
    if shorter == 0 or pa[-shorter:] != pb[-shorter:]:
        return 0
    return shorter


def match_sources(detected: Sequence[str], truth: Sequence[str]) -> dict[str, str]:
    """For every detection source, the truth source it corresponds to."""
    pairs: dict[str, str] = {}
    claimed: dict[str, str] = {}
    for name in detected:
        scored = [(common_ending(name, t), t) for t in truth]
        best = max((s for s, _ in scored), default=0)
        if best == 0:
            shown = ", ".join(list(truth)[:3]) + (", ..." if len(truth) > 3 else "")
            raise CorrespondenceError(
                f"source {name} of the detections has no truth (truth sources: {shown})",
                "sources match by the end of their paths, e.g. samples/clip.mp4 and clip.mp4; "
                "give the truth file of this input")
        chosen = [t for s, t in scored if s == best]
        if len(chosen) > 1:
            raise CorrespondenceError(
                f"source {name} of the detections matches several truth sources "
                f"({', '.join(chosen[:3])})", "write longer paths in the truth file")
        if chosen[0] in claimed:
            raise CorrespondenceError(
                f"sources {claimed[chosen[0]]} and {name} of the detections both match truth "
                f"source {chosen[0]}", "write longer paths in the truth file")
        claimed[chosen[0]] = name
        pairs[name] = chosen[0]
    return pairs


def _by_source(records: Sequence[Record]) -> dict[str, dict[int, Record]]:
    grouped: dict[str, dict[int, Record]] = defaultdict(dict)
    for record in records:
        grouped[record.source][record.frame] = record
    return grouped


def _one_still(name: str, a: dict[int, Record], b: dict[int, Record]) -> bool:
    return len(a) == 1 and len(b) == 1 and is_image_path(Path(name))


def pair_frames(detected: Sequence[Record], truth: Sequence[Record],
                subset: bool = False) -> list[FramePair]:
    """Every scored frame with its truth and detections, in the truth's order.

    With `subset`, truth sources and frames that the detections lack are left out (a run with
    `--stride` or `--max-frames`); without it they are an error."""
    det_by, truth_by = _by_source(detected), _by_source(truth)
    sources = match_sources(list(det_by), list(truth_by))
    missing_sources = [t for t in truth_by if t not in sources.values()]
    if missing_sources and not subset:
        raise CorrespondenceError(
            f"the detections have no records of truth source {missing_sources[0]}"
            + (f" (and {len(missing_sources) - 1} more)" if len(missing_sources) > 1 else ""),
            "run detect on every input of the truth, or pass --subset to score only "
            "the sources and frames the detections have")
    pairs: list[FramePair] = []
    for det_name, truth_name in sources.items():
        det_frames, truth_frames = det_by[det_name], truth_by[truth_name]
        if _one_still(det_name, det_frames, truth_frames):
            (det_record,), (truth_record,) = det_frames.values(), truth_frames.values()
            pairs.append(FramePair(det_name, det_record.frame, truth_record, det_record))
            continue
        extra = sorted(set(det_frames) - set(truth_frames))
        if extra:
            raise CorrespondenceError(
                f"frame {extra[0]} of {det_name} has no truth record"
                + (f" ({len(extra)} frames in all)" if len(extra) > 1 else ""),
                f"the truth covers frames {min(truth_frames)}..{max(truth_frames)} of "
                f"{truth_name}; check that both describe the same video")
        lacking = sorted(set(truth_frames) - set(det_frames))
        if lacking and not subset:
            raise CorrespondenceError(
                f"the detections lack {len(lacking)} frame(s) of {det_name} that the truth "
                f"has (first: frame {lacking[0]})",
                "run detect on every frame, or pass --subset to score only the frames "
                "the detections have")
        for index in sorted(det_frames):
            pairs.append(FramePair(det_name, index, truth_frames[index], det_frames[index]))
    return pairs
