"""`aerovis validate`, `aerovis stages`, `aerovis pipelines`: inspect without reading media."""

from __future__ import annotations

import json
import sys
import types
import typing
from pathlib import Path
from typing import Any

import typer
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from aerovis.calibration import load_calibration
from aerovis.pipeline.errors_format import model_in
from aerovis.pipeline.loader import load_pipeline_file, summarise_pipeline_file
from aerovis.pipeline.shipped import resolve_pipeline, shipped_pipelines
from aerovis.stages import REGISTRY
from aerovis.stages.base import SLOTS


def validate(
    pipeline: str = typer.Argument(..., help="A pipeline YAML file or a shipped name."),
    calibration: Path | None = typer.Option(
        None, "--calibration", "-c", help="Calibration the metric stages would get from detect."
    ),
) -> None:
    """Check a pipeline file without opening any source; exit 2 with the reason if invalid."""
    camera = load_calibration(calibration) if calibration else None
    spec = load_pipeline_file(resolve_pipeline(pipeline), calibration=camera)
    for warning in spec.warnings:
        print(f"aerovis: warning: {warning}", file=sys.stderr)
    chain = " -> ".join(stage.name for stage in spec.stages)
    count = len(spec.stages)
    print(f"ok: {spec.path}: pipeline {spec.name!r}, {count} stage{'s' if count != 1 else ''}: "
          f"{chain}")


def type_name(annotation: Any) -> str:
    """A short, readable name of a parameter's type (`erode|dilate`, `float or null`)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        return "|".join(str(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        named = [type_name(a) for a in args if a is not type(None)]
        return " or ".join(named) + (" or null" if type(None) in args else "")
    if origin is typing.Annotated:
        return type_name(args[0])
    if origin is list:
        return f"list of {type_name(args[0])}" if args else "list"
    return getattr(annotation, "__name__", str(annotation))


def _default(field: FieldInfo) -> Any:
    """The default as plain data: a factory's product too, a model as its mapping."""
    if field.default_factory is not None:
        value = field.default_factory()  # type: ignore[call-arg]
    else:
        value = None if field.default is PydanticUndefined else field.default
    return value.model_dump(mode="json") if isinstance(value, BaseModel) else value


def _describe_fields(model: type[BaseModel]) -> list[dict[str, Any]]:
    """Name, type, default and description of each field; a list of models lists theirs."""
    rows = []
    for pname, field in model.model_fields.items():
        row: dict[str, Any] = {
            "name": pname,
            "type": type_name(field.annotation),
            "required": field.is_required(),
            "default": _default(field),
            "description": field.description or "",
        }
        nested = model_in(field.annotation)  # the rules of `events`, `intensity_mask.dark`
        if nested is not None:
            row["fields"] = _describe_fields(nested)
        rows.append(row)
    return rows


def stage_catalogue() -> list[dict[str, Any]]:
    """Every registered stage with its slots and parameters, as plain data."""
    catalogue = []
    for name in sorted(REGISTRY):
        cls = REGISTRY[name]
        params = _describe_fields(cls.Params)
        catalogue.append({"name": name, "summary": cls.summary, "reads": list(cls.reads),
                          "writes": list(cls.writes), "params": params})
    return catalogue


def stages(
    as_json: bool = typer.Option(False, "--json", help="Print the catalogue as JSON."),
) -> None:
    """List every stage with its parameters, types, defaults and units."""
    catalogue = stage_catalogue()
    if as_json:
        print(json.dumps({"stages": catalogue, "slots": SLOTS}, indent=2))
        return
    for entry in catalogue:
        print(f"{entry['name']}: {entry['summary']}")
        print(f"  reads {', '.join(entry['reads']) or '-'}; "
              f"writes {', '.join(entry['writes']) or '-'}")
        for p in entry["params"]:
            default = "required" if p["required"] else f"default {json.dumps(p['default'])}"
            print(f"  {p['name']} ({p['type']}; {default}): {p['description']}")
            for f in p.get("fields", []):
                inner = "required" if f["required"] else f"default {json.dumps(f['default'])}"
                print(f"    - {f['name']} ({f['type']}; {inner}): {f['description']}")
        print()
    print("slots: " + "; ".join(f"{k}: {v}" for k, v in SLOTS.items()))


def pipelines(
    as_json: bool = typer.Option(False, "--json", help="Print the list as JSON."),
) -> None:
    """List the shipped pipelines (usable by name with `--pipeline`)."""
    rows = []
    for name, path in shipped_pipelines().items():
        summary = summarise_pipeline_file(path)
        rows.append({"name": name, "path": str(path), "description": summary.description,
                     "stages": summary.stage_names})
    if as_json:
        print(json.dumps(rows, indent=2))
        return
    width = max((len(r["name"]) for r in rows), default=0)
    for row in rows:
        print(f"{row['name']:<{width}}  {row['description']}")
        print(f"{'':<{width}}  {' -> '.join(row['stages'])}  ({row['path']})")
