"""The pipelines shipped with aerovis, and resolving `--pipeline NAME_OR_FILE`."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from aerovis.errors import PipelineError
from aerovis.pipeline.errors_format import suggest

DEFAULT_PIPELINE = "red-obstacle"


def shipped_dir() -> Path:
    """Folder of the shipped YAML files: package data when installed, else the checkout's."""
    installed = Path(str(resources.files("aerovis"))) / "pipelines"
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[3] / "pipelines"


def shipped_pipelines() -> dict[str, Path]:
    """Shipped pipeline names (file stems) to their files, sorted by name."""
    folder = shipped_dir()
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.yaml"), key=lambda p: p.stem)}


def resolve_pipeline(name_or_path: str) -> Path:
    """A file path as given, or the file of a shipped pipeline name."""
    candidate = Path(name_or_path)
    looks_like_file = candidate.suffix in (".yaml", ".yml") or len(candidate.parts) > 1
    if (looks_like_file and not candidate.is_dir()) or candidate.is_file():
        return candidate
    shipped = shipped_pipelines()
    if name_or_path in shipped:
        return shipped[name_or_path]
    if candidate.is_dir():
        raise PipelineError(f"pipeline {name_or_path} is a folder",
                            "give a pipeline YAML file, or a shipped name "
                            "(see `aerovis pipelines`)")
    raise PipelineError(
        f"no shipped pipeline named {name_or_path!r}{suggest(name_or_path, list(shipped))}",
        f"shipped: {', '.join(shipped) or 'none'}; or give a path to a .yaml file",
    )
