"""Load a pipeline YAML file into ready-to-run stages, refusing anything inconsistent.

Checked before any frame is read: the top-level keys, `version`, every stage name and its
parameters (typed, unknown keys refused), and that each stage only reads slots that an earlier
stage wrote. Every error names the file, the line and the key path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from aerovis.calibration import Calibration
from aerovis.errors import AerovisError, PipelineError
from aerovis.pipeline.errors_format import describe_validation, format_path, suggest
from aerovis.pipeline.located_yaml import KeyPath, LocatedDocument, parse_located
from aerovis.stages import REGISTRY
from aerovis.stages.base import Stage, StageSetup

SUPPORTED_VERSIONS = (1,)
TOP_LEVEL_KEYS = ("version", "name", "description", "stages")
#: A pipeline is a short YAML file; anything larger is a wrong path (a video, a log).
MAX_PIPELINE_BYTES = 1 << 20
#: Slots every frame starts with.
INITIAL_SLOTS = frozenset({"image"})


@dataclass(frozen=True)
class PipelineSpec:
    """A validated pipeline: its name, file, and constructed stages in order."""

    name: str
    description: str
    path: Path | None
    stages: list[Stage]
    #: Problems that do not stop the pipeline (e.g. a rule for a label no stage emits).
    warnings: list[str] = field(default_factory=list)


class _Reporter:
    """Builds `file:line: key.path: message` errors from a located document."""

    def __init__(self, doc: LocatedDocument, filename: str) -> None:
        self.doc = doc
        self.filename = filename

    def where(self, path: KeyPath) -> str:
        """`file:line: key.path` for a key path."""
        line = self.doc.line_of(path)
        location = f"{self.filename}:{line}" if line else self.filename
        key = format_path(path)
        return f"{location}: {key}" if key else location

    def error(self, path: KeyPath, message: str, hint: str | None = None) -> PipelineError:
        return PipelineError(f"{self.where(path)}: {message}", hint)


@dataclass(frozen=True)
class PipelineSummary:
    """A pipeline file's name, description and stage names, read without building stages
    (which may load networks)."""

    name: str
    description: str
    stage_names: list[str]


def summarise_pipeline_file(path: Path) -> PipelineSummary:
    """Name, description and stage names of a pipeline file, validated only as YAML."""
    doc = parse_located(path.read_text(encoding="utf-8"), str(path))
    top = doc.value if isinstance(doc.value, dict) else {}
    stages = top.get("stages") if isinstance(top.get("stages"), list) else []
    names = [item if isinstance(item, str) else next(iter(item), "?")
             for item in stages if isinstance(item, str | dict)]
    return PipelineSummary(str(top.get("name", path.stem)), str(top.get("description", "")),
                           [str(n) for n in names])


def load_pipeline_file(path: Path, calibration: Calibration | None = None,
                       hfov_deg: float | None = None) -> PipelineSpec:
    """Read and validate a pipeline file; `calibration` (and the camera's horizontal field of
    view `hfov_deg`) are the command line's, if any."""
    try:
        if path.is_file() and path.stat().st_size > MAX_PIPELINE_BYTES:
            raise PipelineError(
                f"{path} is {path.stat().st_size / 2**20:.1f} MiB, too large for a pipeline file",
                "a pipeline is a short YAML file; check that --pipeline names the right file",
            )
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PipelineError(
            f"pipeline file not found: {path}",
            "give a path to a YAML file or a shipped name (see `aerovis pipelines`)",
        ) from None
    except UnicodeDecodeError:
        raise PipelineError(f"pipeline file {path} is not UTF-8 text (a video or an image?)",
                            "give the pipeline's YAML file") from None
    except OSError as exc:
        raise PipelineError(f"cannot read pipeline file {path}: {exc}") from None
    return load_pipeline_text(text, filename=str(path), base_dir=path.resolve().parent,
                              default_name=path.stem, path=path, calibration=calibration,
                              hfov_deg=hfov_deg)


def load_pipeline_text(
    text: str, filename: str, base_dir: Path, default_name: str = "pipeline",
    path: Path | None = None, calibration: Calibration | None = None,
    hfov_deg: float | None = None,
) -> PipelineSpec:
    """Validate pipeline YAML given as text; relative paths resolve against `base_dir`."""
    doc = parse_located(text, filename)
    report = _Reporter(doc, filename)
    top = doc.value
    if not isinstance(top, dict):
        raise report.error((), "a pipeline must be a mapping with `version` and `stages`")
    for key in top:
        if key not in TOP_LEVEL_KEYS:
            raise report.error(
                (key,),
                f"unknown key{suggest(str(key), list(TOP_LEVEL_KEYS))}; "
                f"valid keys: {', '.join(TOP_LEVEL_KEYS)}",
            )
    _check_version(top, report)
    name = _text_field(top, "name", default_name, report)
    description = _text_field(top, "description", "", report)
    raw_stages = top.get("stages")
    if not isinstance(raw_stages, list) or not raw_stages:
        raise report.error(
            ("stages",), "the pipeline has no stages",
            "list at least one, e.g. `stages: [{hsv_mask: {...}}, {contours: {}}, {emit: {}}]`",
        )
    setup = StageSetup(base_dir=base_dir, calibration=calibration, hfov_deg=hfov_deg)
    stages = [_build_stage(i, item, setup, report) for i, item in enumerate(raw_stages)]
    _check_data_flow(stages, report)
    return PipelineSpec(name=name, description=description, path=path, stages=stages,
                        warnings=_label_warnings(stages, report))


def _check_version(top: dict[str, Any], report: _Reporter) -> None:
    version = top.get("version")
    if version is None:
        raise report.error((), "missing `version`", "add `version: 1` at the top")
    if type(version) is not int or version not in SUPPORTED_VERSIONS:
        raise report.error(
            ("version",), f"unsupported version {version!r}",
            f"this aerovis reads version {', '.join(map(str, SUPPORTED_VERSIONS))}",
        )


def _text_field(top: dict[str, Any], key: str, default: str, report: _Reporter) -> str:
    value = top.get(key, default)
    if not isinstance(value, str):
        raise report.error((key,), f"must be text (got {value!r})")
    return value


def _build_stage(index: int, item: Any, setup: StageSetup, report: _Reporter) -> Stage:
    """One list item (`name` or `{name: {params}}`) to a constructed stage."""
    where: KeyPath = ("stages", index)
    if isinstance(item, str):
        stage_name, raw_params = item, {}
    elif isinstance(item, dict) and len(item) == 1:
        stage_name, raw_params = next(iter(item.items()))
    else:
        raise report.error(
            where, "each stage is one `name: {parameters}` mapping (or a bare name)",
            "start a new `- ` list item for every stage",
        )
    names = sorted(REGISTRY)
    if stage_name not in REGISTRY:
        raise report.error(
            where, f"unknown stage {stage_name!r}{suggest(str(stage_name), names)}",
            f"valid stages: {', '.join(names)}",
        )
    where = (*where, stage_name)
    if raw_params is None:
        raw_params = {}
    if not isinstance(raw_params, dict):
        raise report.error(where, f"parameters must be a mapping (got {raw_params!r})",
                           "write `{}` for the defaults")
    cls = REGISTRY[stage_name]
    try:
        params = cls.Params.model_validate(raw_params)
    except ValidationError as exc:
        rel, message, more = describe_validation(exc, cls.Params)
        extra = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
        raise report.error((*where, *rel), message + extra) from None
    try:
        return cls(params, setup)
    except AerovisError as exc:
        raise type(exc)(f"{report.where(where)}: {exc.message}", exc.hint) from None
    except (OSError, ValueError) as exc:
        raise report.error(where, str(exc)) from None


def _check_data_flow(stages: list[Stage], report: _Reporter) -> None:
    """Every slot a stage reads must have been written before it; something must be emitted."""
    available = set(INITIAL_SLOTS)
    for index, stage in enumerate(stages):
        missing = [slot for slot in stage.slots_read() if slot not in available]
        if missing:
            writers = sorted(
                n for n, c in REGISTRY.items()
                if missing[0] in c.writes and missing[0] not in c.reads
            )
            raise report.error(
                ("stages", index, stage.name),
                f"reads `{missing[0]}`, which no earlier stage writes",
                f"put one of {', '.join(writers)} before it" if writers else None,
            )
        available.update(stage.slots_written())
    if "detections" not in available:
        raise report.error(
            ("stages",), "no stage writes detections, so every record would be empty",
            "end the pipeline with `emit` (or a detector stage)",
        )


def labels_emitted(spec: PipelineSpec) -> frozenset[str] | None:
    """Every label the pipeline's detections can carry (None: a detector cannot say)."""
    known: set[str] = set()
    for stage in spec.stages:
        emitted = stage.labels_emitted()
        if emitted is None and "detections" in stage.slots_written() \
                and "detections" not in stage.slots_read():
            return None
        known |= emitted or set()
    return frozenset(known)


def _label_warnings(stages: list[Stage], report: _Reporter) -> list[str]:
    """A warning for each label a stage's parameters name that no stage before it emits, when
    every stage writing detections says which labels it gives."""
    known: set[str] = set()
    warnings = []
    for index, stage in enumerate(stages):
        used = stage.labels_used() - known
        if used:
            label = sorted(used)[0]
            emits = ", ".join(sorted(known)) or "none"
            warnings.append(f"{report.where(('stages', index, stage.name))}: no earlier stage "
                            f"emits label {label!r} (labels emitted: {emits}), so its rule "
                            "never matches; check the spelling")
        emitted = stage.labels_emitted()
        if emitted is None and "detections" in stage.slots_written() \
                and "detections" not in stage.slots_read():
            return []  # a detector that cannot say its labels: nothing to check against
        known |= emitted or set()
    return warnings
