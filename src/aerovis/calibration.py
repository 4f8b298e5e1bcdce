"""Camera calibrations: the focal length in pixels (and, from a chessboard, the principal point
and distortion), stored as YAML, one file per camera and resolution.

The pinhole model gives metric size from pixels: a flat object of area A m2 facing the camera at
distance d m covers A * fx * fy / d^2 pixels. A reference picture of a known object at a known
distance (seed 001's calibration) therefore fixes f = d * sqrt(area_px / area_m2).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from aerovis.errors import CalibrationError, not_utf8
from aerovis.outputs import write_whole

KIND = "aerovis-calibration"
_ASPECT_TOLERANCE = 0.01
#: Focal lengths outside this range (px) are a mistake (a unit slip), not a camera; the bound
#: also keeps every metric field finite.
MIN_FOCAL_PX = 1.0
MAX_FOCAL_PX = 1e7


def plausible_focal(focal_px: float) -> bool:
    """Finite and within MIN_FOCAL_PX..MAX_FOCAL_PX."""
    return math.isfinite(focal_px) and MIN_FOCAL_PX <= focal_px <= MAX_FOCAL_PX


@dataclass(frozen=True)
class Calibration:
    """Intrinsics of one camera at one resolution."""

    image_size: tuple[int, int]
    fx_px: float
    fy_px: float
    cx_px: float | None = None
    cy_px: float | None = None
    dist_coeffs: tuple[float, ...] | None = None
    camera: str = "camera"
    #: How it was made: a reference object (area_px, area_m2, distance_m, ...) or a chessboard.
    source: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_reference(
        cls, image_size: tuple[int, int], area_px: float, area_m2: float, distance_m: float,
        camera: str = "camera", **source: Any,
    ) -> Calibration:
        """The calibration implied by an object of `area_m2` covering `area_px` at `distance_m`."""
        focal = distance_m * math.sqrt(area_px / area_m2)
        if not plausible_focal(focal):
            raise CalibrationError(
                f"{area_px:.0f} px for {area_m2:g} m^2 at {distance_m:g} m give a focal length "
                f"of {focal:.4g} px, outside {MIN_FOCAL_PX:g}..{MAX_FOCAL_PX:g}",
                "check the units: --area in square metres, --dist in metres",
            )
        details = {"method": "reference-object", "area_px": round(area_px, 1),
                   "area_m2": area_m2, "distance_m": distance_m, **source}
        return cls(image_size=image_size, fx_px=focal, fy_px=focal, camera=camera,
                   source=details)

    def principal_point(self) -> tuple[float, float]:
        """(cx, cy) in pixels; the image centre when the calibration does not know it."""
        width, height = self.image_size
        cx = (width - 1) / 2 if self.cx_px is None else self.cx_px
        cy = (height - 1) / 2 if self.cy_px is None else self.cy_px
        return cx, cy

    def px_per_m(self, distance_m: float) -> float:
        """Pixels per metre on a wall facing the camera at `distance_m` (geometric mean)."""
        return math.sqrt(self.fx_px * self.fy_px) / distance_m

    def for_size(self, width: int, height: int) -> Calibration:
        """This calibration for frames of another size: scaled if the aspect ratio matches."""
        cal_w, cal_h = self.image_size
        if (width, height) == (cal_w, cal_h):
            return self
        if abs(width / height - cal_w / cal_h) > _ASPECT_TOLERANCE * cal_w / cal_h:
            raise CalibrationError(
                f"the calibration is for {cal_w}x{cal_h} frames but these are {width}x{height}, "
                "another aspect ratio",
                f"calibrate at {width}x{height} (aerovis calibrate)",
            )
        scale = width / cal_w
        return replace(
            self, image_size=(width, height), fx_px=self.fx_px * scale, fy_px=self.fy_px * scale,
            cx_px=None if self.cx_px is None else self.cx_px * scale,
            cy_px=None if self.cy_px is None else self.cy_px * scale,
        )

    def to_yaml(self) -> str:
        data = {"version": 1, "kind": KIND, **asdict(self)}
        data["image_size"] = list(self.image_size)
        if self.dist_coeffs is not None:
            data["dist_coeffs"] = list(self.dist_coeffs)
        return yaml.safe_dump(data, sort_keys=False)

    def save(self, path: Path) -> None:
        """Write the YAML whole or not at all: to a temporary file beside `path`, renamed
        over it when complete (a device such as /dev/stdout is written directly)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        write_whole(path, self.to_yaml())


def load_calibration(path: Path) -> Calibration:
    """Read a calibration file, refusing anything missing or malformed with a clear line."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CalibrationError(
            f"calibration file not found: {path}", "make one with `aerovis calibrate`"
        ) from None
    except IsADirectoryError:
        raise CalibrationError(f"calibration {path} is a folder",
                               "give the YAML file `aerovis calibrate` wrote") from None
    except UnicodeDecodeError as exc:
        raise CalibrationError(f"cannot read calibration {path}: {not_utf8(exc)}",
                               "give the YAML file `aerovis calibrate` wrote") from None
    except (OSError, yaml.YAMLError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CalibrationError(f"cannot read calibration {path}: {reason}") from None
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise CalibrationError(
            f"{path} is not an aerovis calibration (no `kind: {KIND}`)",
            "make one with `aerovis calibrate`",
        )
    try:
        width, height = (int(v) for v in data["image_size"])
        fx, fy = float(data["fx_px"]), float(data["fy_px"])
        cx = None if data.get("cx_px") is None else float(data["cx_px"])
        cy = None if data.get("cy_px") is None else float(data["cy_px"])
        coeffs = data.get("dist_coeffs")
        dist = None if coeffs is None else tuple(float(c) for c in coeffs)
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(
            f"calibration {path} is malformed: {type(exc).__name__} {exc}",
            "it needs image_size [w, h], fx_px and fy_px",
        ) from None
    if width <= 0 or height <= 0 or not all(plausible_focal(f) for f in (fx, fy)):
        raise CalibrationError(
            f"calibration {path}: image size and focal lengths must be positive and finite, "
            f"focal lengths between {MIN_FOCAL_PX:g} and {MAX_FOCAL_PX:g} px"
        )
    source = data.get("source") or {}
    if not isinstance(source, dict):
        raise CalibrationError(f"calibration {path} is malformed: `source` must be a mapping")
    return Calibration(image_size=(width, height), fx_px=fx, fy_px=fy, cx_px=cx, cy_px=cy,
                       dist_coeffs=dist, camera=str(data.get("camera", "camera")),
                       source=dict(source))
