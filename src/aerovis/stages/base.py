"""The stage contract: typed parameters, declared reads and writes, a per-frame `process`.

A stage is registered by name. Its parameters are a pydantic model that refuses unknown keys
and coerces nothing (YAML is already typed: `2.0` is not an iteration count). Heavy resources
load once in `__init__`; `process` runs per frame. A stage that keeps state across the frames
of one source (persistence, tracks) sets `stateful` and clears that state in `reset`, which the
runner calls at the start of every source; other stages keep no state between frames. A stage
that is safe to run on several frames at once on different threads sets `concurrent`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from aerovis.frame import Blob, Detection, Frame

if TYPE_CHECKING:
    from aerovis.calibration import Calibration

#: The named slots a frame's context can hold, with what each is.
SLOTS: dict[str, str] = {
    "image": "the decoded BGR frame (uint8, HxWx3)",
    "hsv": "the frame in OpenCV HSV (H 0..179, S and V 0..255)",
    "gray": "the frame in grayscale (uint8, HxW)",
    "mask": "a binary mask (uint8, 0 or 255)",
    "edges": "a binary edge map (uint8, 0 or 255), e.g. from canny",
    "contours": "candidate regions (contours with area, box and centre)",
    "polygons": "the contours' simplified polygons (vertex counts), from `polygon`",
    "detections": "labelled detections written to the output",
    "tracks": "the detections carry track ids (`track_id`), from `track`",
    "ttc": "the tracked detections carry `ttc_s`, from `time_to_contact`",
    "events": "event records written after the frame's record, from `events`",
    "transmission": "the share of the scene's light that reaches the camera through haze "
    "(1: clear), from `normalize_light`",
}


class Params(BaseModel):
    """Base of every stage's parameters: strict types, unknown keys refused, immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


@dataclass(slots=True)
class FrameContext:
    """What the stages of one frame read and write, by slot name."""

    frame: Frame
    image: np.ndarray
    hsv: np.ndarray | None = None
    #: The image `hsv` was computed from: a later stage that replaces `image` makes it stale.
    hsv_of: np.ndarray | None = None
    gray: np.ndarray | None = None
    mask: np.ndarray | None = None
    edges: np.ndarray | None = None
    #: Camera-to-wall distance for this frame (`--distance`, `--distance-log`), if known.
    distance_m: float | None = None
    #: Frame-level output fields a stage adds to the record (e.g. `proceed`).
    fields: dict[str, Any] = field(default_factory=dict)
    #: Problems that did not stop the frame (e.g. no distance for metric fields); the runner
    #: counts them over the run.
    warnings: list[str] = field(default_factory=list)
    contours: list[Blob] = field(default_factory=list)
    #: How much of the scene's light comes through the haze (1: clear), as `normalize_light`
    #: estimated it; dehazing amplifies noise by its inverse.
    transmission: float | None = None
    detections: list[Detection] = field(default_factory=list)
    #: Event records (`event`, what caused it) the runner writes after the frame's record.
    events: list[dict[str, Any]] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class StageSetup:
    """What a stage may need at construction: where relative paths resolve from, and the
    calibration given on the command line (`--calibration`), if any."""

    base_dir: Path
    calibration: Calibration | None = None
    #: The camera's horizontal field of view (`--hfov-deg`), for angles without a calibration.
    hfov_deg: float | None = None

    def resolve(self, path: str | Path) -> Path:
        """A path from a pipeline file: relative ones are relative to that file's folder."""
        candidate = Path(path).expanduser()
        return candidate if candidate.is_absolute() else self.base_dir / candidate


class Stage:
    """Base class of all stages; subclasses set the class attributes and `process`."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Params: ClassVar[type[Params]]
    reads: ClassVar[tuple[str, ...]] = ()
    writes: ClassVar[tuple[str, ...]] = ()
    #: True when `process` keeps state from one frame to the next of the same source.
    stateful: ClassVar[bool] = False
    #: True when `process` may run on several frames at once on different threads: it only
    #: reads its parameters and what it built in `__init__`, and writes only into `ctx`.
    #: The detect loop runs such leading stages of upcoming frames on worker threads.
    concurrent: ClassVar[bool] = False

    def __init__(self, params: Any, setup: StageSetup) -> None:
        self.params = params
        self.setup = setup

    def slots_read(self) -> tuple[str, ...]:
        """Slots this instance reads (may depend on its parameters)."""
        return self.reads

    def slots_written(self) -> tuple[str, ...]:
        """Slots this instance writes (may depend on its parameters)."""
        return self.writes

    def uses_distance(self) -> bool:
        """Whether this stage reads each frame's distance (`--distance`, `--distance-log`);
        metric stages that have a calibration do."""
        return False

    def labels_emitted(self) -> frozenset[str] | None:
        """Labels this stage may give detections (None: it writes none, or cannot say)."""
        return None

    def labels_used(self) -> frozenset[str]:
        """Labels this stage's parameters name (the loader warns about any no stage emits)."""
        return frozenset()

    def reset(self) -> None:
        """Forget what earlier frames left behind; called at the start of every source."""

    def process(self, ctx: FrameContext) -> None:  # pragma: no cover - abstract
        """Run on one frame: read slots from `ctx`, write results back into it."""
        raise NotImplementedError


REGISTRY: dict[str, type[Stage]] = {}


def register(cls: type[Stage]) -> type[Stage]:
    """Class decorator adding a stage to the registry under its `name`."""
    if cls.name in REGISTRY:
        raise RuntimeError(f"stage {cls.name!r} registered twice")
    REGISTRY[cls.name] = cls
    return cls
