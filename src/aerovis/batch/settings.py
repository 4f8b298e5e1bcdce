"""What every task of a batch run shares: the pipeline and the options that shape records.

It travels to each worker (a spawned process, or a Ray worker on another machine) as plain
data; the worker builds its own pipeline from it. A shipped pipeline travels by name, so a
worker uses its own installed copy; a pipeline file travels as its text, its relative paths
resolving against the file's folder (which a remote worker must see at the same path, like
the inputs, the calibration and the distance log).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from aerovis.calibration import load_calibration
from aerovis.distance import DistanceOf, constant_distance, load_distance_log
from aerovis.pipeline.loader import PipelineSpec, load_pipeline_file, load_pipeline_text
from aerovis.pipeline.shipped import resolve_pipeline, shipped_pipelines
from aerovis.sources.base import FrameSelection


@dataclass(frozen=True)
class RunSettings:
    """The options of a batch run that every task needs, as plain values."""

    pipeline: str
    #: The pipeline file's text, when `pipeline` is a file rather than a shipped name.
    pipeline_text: str | None
    calibration: str | None = None
    hfov_deg: float | None = None
    distance_m: float | None = None
    distance_log: str | None = None
    distance_tolerance: float | None = None
    start: int = 0
    stride: int = 1
    max_frames: int | None = None
    events_only: bool = False
    profile: bool = False
    #: How a worker uses its cores (see `for_cores`); a one-core worker by default: the
    #: batch's parallelism is its worker processes, one a core.
    #: OpenCV's threads (its own parallel loops).
    opencv_threads: int = 1
    #: Stage worker threads (`run_detect`'s `stage_threads`; 0: on the worker's one thread).
    stage_threads: int = 0
    #: Frames decoded ahead on a reader thread (0: decoded inline, in the worker's loop).
    read_ahead_frames: int = 0
    #: FFmpeg's decoder threads for a video (None: the plain run's, `VideoSource`'s default).
    decoder_threads: int | None = 1

    @classmethod
    def of(cls, pipeline: str, **options: object) -> RunSettings:
        """Settings for `--pipeline NAME_OR_FILE`: a shipped name stays a name."""
        path = resolve_pipeline(pipeline)
        shipped = shipped_pipelines()
        if pipeline in shipped and shipped[pipeline] == path:
            return cls(pipeline=pipeline, pipeline_text=None, **options)  # type: ignore[arg-type]
        text = path.read_text(encoding="utf-8")
        return cls(pipeline=str(path.resolve()), pipeline_text=text,
                   **options)  # type: ignore[arg-type]

    def for_cores(self, cores: int) -> RunSettings:
        """The thread plan of a worker that may keep `cores` cores busy.

        One core (the usual case: N workers for `--jobs N`): everything on the worker's one
        thread; decoding inline, one FFmpeg thread, no OpenCV threads, so the worker uses one
        core and no more (a reader thread gains nothing on one core, see
        benchmarks/batch.py's `--only w`). More cores (fewer tasks than `--jobs`): the plain
        `aerovis detect` plan, one stage thread per core, which decode too (a reader thread
        only for a pipeline without concurrent stages)."""
        if cores <= 1:
            return replace(self, opencv_threads=1, stage_threads=0, read_ahead_frames=0,
                           decoder_threads=1)
        return replace(self, opencv_threads=cores, stage_threads=cores, read_ahead_frames=4,
                       decoder_threads=None)

    @property
    def selection(self) -> FrameSelection:
        return FrameSelection(self.start, self.stride, self.max_frames)

    def fingerprint(self) -> str:
        """Changes when anything that changes the records changes: the pipeline's text, the
        calibration's and the distance log's contents, the frame selection, the options."""
        digest = hashlib.sha256()
        values = asdict(self)
        for key in ("profile", "opencv_threads", "stage_threads", "read_ahead_frames",
                    "decoder_threads", "pipeline_text"):
            values.pop(key)
        text = self.pipeline_text
        if text is None:
            text = resolve_pipeline(self.pipeline).read_text(encoding="utf-8")
        digest.update(json.dumps(values, sort_keys=True).encode())
        digest.update(text.encode())
        for extra in (self.calibration, self.distance_log):
            if extra is not None:
                digest.update(Path(extra).read_bytes())
        return digest.hexdigest()[:16]

    def load_pipeline(self) -> PipelineSpec:
        """The pipeline, built in this process (networks load here)."""
        camera = load_calibration(Path(self.calibration)) if self.calibration else None
        if self.pipeline_text is None:
            return load_pipeline_file(resolve_pipeline(self.pipeline), calibration=camera,
                                      hfov_deg=self.hfov_deg)
        path = Path(self.pipeline)
        return load_pipeline_text(self.pipeline_text, filename=str(path), base_dir=path.parent,
                                  default_name=path.stem, path=path, calibration=camera,
                                  hfov_deg=self.hfov_deg)

    def distance_of(self) -> DistanceOf | None:
        if self.distance_m is not None:
            return constant_distance(self.distance_m)
        if self.distance_log is not None:
            return load_distance_log(Path(self.distance_log), self.distance_tolerance)
        return None
