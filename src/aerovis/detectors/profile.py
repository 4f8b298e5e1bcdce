"""Model profiles: which files a detector needs, how to feed it and how to read its output.

A profile is a YAML file shipped in `aerovis/detectors/profiles/` (listed by `aerovis models`)
or given by path. File paths in a profile are either `package:DIST/FILE` (a file that an
installed Python package carries, such as the default person model) or paths, relative to
the pipeline file that uses them; a bare file name not found there is looked up on the model
search path (`AEROVIS_MODELS`, then the user cache: see `detectors/store.py`). A profile
whose model can be fetched says where from, with a pinned sha256 (`download`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from aerovis.detectors.store import describe_search_path, find_model_file
from aerovis.errors import PipelineError, not_utf8

PROFILES_DIR = Path(__file__).resolve().parent / "profiles"


class Download(BaseModel):
    """Where `aerovis models fetch NAME` gets a profile's model file, pinned by its sha256."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(description="the name given to `aerovis models fetch`")
    url: str
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    size_bytes: int | None = Field(None, gt=0)


class ModelProfile(BaseModel):
    """How to load and run one detector."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    description: str = ""
    format: Literal["caffe", "darknet", "onnx", "tensorflow"]
    model: str = Field(description="weights file (.caffemodel, .weights, .onnx, .pb)")
    config: str | None = Field(
        None, description=".prototxt, .cfg or .pbtxt; null for ONNX, or a TensorFlow SSD "
        "whose text graph aerovis builds"
    )
    input_size: tuple[int, int] = Field(description="network input, [width, height] px")
    scale: float = 1.0
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    swap_rb: bool = False
    decoder: Literal["ssd", "yolo", "yolov5", "yolov8", "yolox"]
    resize: Literal["stretch", "letterbox"] = Field(
        "stretch", description="stretch the frame to the input, or keep its aspect ratio and "
        "pad the bottom and right (what YOLOX and most recent detectors were trained with)")
    pad_value: float = Field(114.0, ge=0, le=255, description="letterbox padding grey level")
    classes: list[str] = Field(min_length=1, description="class names by class id")
    source: str = Field("", description="where the files come from, for error messages")
    download: Download | None = None


def shipped_profiles() -> dict[str, Path]:
    """Names of the shipped profiles and their files."""
    return {p.stem: p for p in sorted(PROFILES_DIR.glob("*.yaml"))}


def load_profile(name_or_path: str, base_dir: Path) -> ModelProfile:
    """A shipped profile by name, or a profile file (relative to `base_dir`)."""
    shipped = shipped_profiles()
    path = shipped.get(name_or_path)
    if path is None:
        path = Path(name_or_path) if Path(name_or_path).is_absolute() else base_dir / name_or_path
    if not path.is_file():
        raise PipelineError(
            f"no model profile {name_or_path!r}",
            f"shipped: {', '.join(shipped)} (see `aerovis models`), or a path to a profile YAML",
        )
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        reason = str(exc).splitlines()[0] if str(exc) else "invalid YAML"
        raise PipelineError(f"model profile {path}: invalid YAML: {reason}") from None
    except UnicodeDecodeError as exc:
        raise PipelineError(f"model profile {path}: {not_utf8(exc)}",
                            "give a profile YAML (see `aerovis models`)") from None
    if not isinstance(data, dict):
        raise PipelineError(f"model profile {path}: not a profile (a YAML mapping with name, "
                            "format, model, ...)", "see `aerovis models` for complete profiles")
    try:
        return ModelProfile.model_validate(data)
    except ValidationError as exc:
        error = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in error["loc"])
        what = "is required" if error["type"] == "missing" else error["msg"]
        raise PipelineError(f"model profile {path}: {where}: {what}",
                            "see `aerovis models` for complete profiles") from None


def resolve_file(reference: str, base_dir: Path, profile: ModelProfile, what: str) -> Path:
    """The path of a profile's file, or PipelineError naming it and how to get it."""
    if reference.startswith("package:"):
        package, _, inner = reference.removeprefix("package:").partition("/")
        try:
            path = Path(str(resources.files(package) / inner))
        except ModuleNotFoundError:
            path = None
        if path is None or not path.is_file():
            raise PipelineError(f"the {profile.name} {what} ({inner}) is not installed",
                                profile.source or f"install the package {package}")
        return path
    path = Path(reference).expanduser()
    local = path if path.is_absolute() else base_dir / path
    if local.is_file():
        return local
    bare_name = not path.is_absolute() and len(path.parts) == 1
    found = find_model_file(reference) if bare_name else None
    if found is not None:
        return found
    where = f"{local}" + (f", then {describe_search_path()}" if bare_name else "")
    raise PipelineError(f"{profile.name} {what} not found; looked in {where}",
                        obtain_hint(profile))


def obtain_hint(profile: ModelProfile) -> str:
    """How a user gets the profile's model file."""
    if profile.download is not None:
        name = profile.download.name
        return (f"run `aerovis models fetch {name}`, or `aerovis models install {name} FILE` "
                "with a copy you have")
    return profile.source or "check the path in the stage or profile"
