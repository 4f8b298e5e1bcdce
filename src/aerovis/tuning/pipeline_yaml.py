"""Edit a pipeline's parameters as plain YAML data and write the result back, validated.

Tuning changes numbers in a copy of the pipeline's own mapping, so the written file keeps the
stages, names and parameters the user chose (YAML comments are not kept; a header says where
the file came from). Every written file is loaded again with the pipeline loader first.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from aerovis.errors import OutputError, PipelineError
from aerovis.outputs import write_whole
from aerovis.pipeline.loader import PipelineSpec, load_pipeline_text
from aerovis.pipeline.located_yaml import parse_located

#: A path into the pipeline mapping below `stages`: (stage index, field, index or key ...).
ParamPath = tuple[int | str, ...]


def read_raw(path: Path) -> dict[str, Any]:
    """The pipeline file as plain data, parsed as the loader parses it (so `on: edges` stays
    the key `on`, not YAML 1.1's True)."""
    data = parse_located(path.read_text(encoding="utf-8"), str(path)).value
    if not isinstance(data, dict):
        raise PipelineError(f"{path}: a pipeline must be a mapping")
    return data


def stage_params(raw: dict[str, Any], index: int) -> dict[str, Any]:
    """The parameter mapping of stage `index`, made explicit (a bare name becomes `{}`)."""
    item = raw["stages"][index]
    if isinstance(item, str):
        item = raw["stages"][index] = {item: {}}
    name = next(iter(item))
    if item[name] is None:
        item[name] = {}
    return item[name]


def set_value(raw: dict[str, Any], spec: PipelineSpec, path: ParamPath, value: Any) -> None:
    """Set one parameter in `raw`; a field left at its default is first written out in full
    (from the validated stage) so that a nested value has somewhere to go."""
    index, field, *rest = path
    assert isinstance(index, int) and isinstance(field, str)
    params = stage_params(raw, index)
    if field not in params:
        params[field] = spec.stages[index].params.model_dump(mode="json")[field]
    if not rest:
        params[field] = value
        return
    target: Any = params[field]
    for key in rest[:-1]:
        target = target[key]
    target[rest[-1]] = value


def with_values(raw: dict[str, Any], spec: PipelineSpec,
                values: dict[ParamPath, Any]) -> dict[str, Any]:
    """A copy of `raw` with the given parameters set."""
    out = copy.deepcopy(raw)
    for path, value in values.items():
        set_value(out, spec, path, value)
    return out


class _FlowLists(yaml.SafeDumper):
    """Lists of numbers and mappings of plain values on one line (`{op: erode, kernel_px:
    3}`), as the shipped pipelines are written; the rest in block style."""


def _flat(value: Any) -> bool:
    if isinstance(value, dict):
        return False
    return all(_flat(v) for v in value) if isinstance(value, list) else True


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=_flat(data))


def _represent_dict(dumper: yaml.SafeDumper, data: dict[str, Any]) -> yaml.Node:
    plain = all(not isinstance(v, dict | list) for v in data.values())
    return dumper.represent_mapping("tag:yaml.org,2002:map", data, flow_style=plain and
                                    bool(data) and len(data) <= 4)


_FlowLists.add_representer(list, _represent_list)
_FlowLists.add_representer(dict, _represent_dict)


def dump(raw: dict[str, Any], header: str) -> str:
    """YAML text of a pipeline mapping, after `header` lines as comments."""
    body = yaml.dump(raw, Dumper=_FlowLists, sort_keys=False, default_flow_style=False,
                     width=100)
    comments = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comments + body


def validate_text(text: str, where: Path, base_dir: Path) -> PipelineSpec:
    """Load YAML text with the pipeline loader; relative paths resolve against `base_dir`."""
    return load_pipeline_text(text, filename=str(where), base_dir=base_dir,
                              default_name=where.stem, path=where)


def write_pipeline(text: str, out: Path, base_dir: Path) -> None:
    """Validate and write a pipeline file (complete, or not at all)."""
    validate_text(text, out, base_dir)
    try:
        write_whole(out, text)
    except OSError as exc:
        raise OutputError(f"cannot write {out}: {exc.strerror or exc}",
                         "check that the folder exists and is writable") from None
