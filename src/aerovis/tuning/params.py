"""The numeric parameters of a pipeline that `tune` can search, with their ranges.

Every whole-number and real-number leaf of every stage's validated parameters is a candidate,
named by the same key path the loader prints in errors (`stages[4].enclosing_circle.
min_radius_px`; `enclosing_circle.min_radius_px` when the stage name is unique). By default
`tune` searches the mask parameters (numbers of stages that make the mask, such as `hsv_mask`
and `intensity_mask`, except upper saturation and value bounds at 255) and the size rules
(`min_*` and `max_*` numbers in px or m² of the other stages). Parameters left unset (null)
have no value to start from and are not searched.

Each parameter gets a search interval: its bounds from the parameter model where it has them
(`ge`, `le`, ...; hue 0..179, saturation and value 0..255), else from 0 (or four times a
negative start) to four times its start (at least start + 10).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from aerovis.errors import UsageError
from aerovis.pipeline.errors_format import format_path, suggest
from aerovis.pipeline.loader import PipelineSpec
from aerovis.tuning.pipeline_yaml import ParamPath

SIZE_FIELD = re.compile(r"^(min|max)_.*_(px|m2)$")


@dataclass(frozen=True)
class NumericParam:
    """One searchable number: where it is, its start value and the interval searched."""

    path: ParamPath
    name: str
    start: float
    low: float
    high: float
    integer: bool

    def value(self, unit: float) -> int | float:
        """The parameter's value at `unit` in [0, 1] of its interval."""
        raw = self.low + min(max(unit, 0.0), 1.0) * (self.high - self.low)
        return round(raw) if self.integer else round(raw, 4)

    def unit(self, value: float) -> float:
        span = self.high - self.low
        return (value - self.low) / span if span > 0 else 0.0


def _field_bounds(model: BaseModel, field: str) -> tuple[float | None, float | None, bool]:
    """(lower, upper, strict lower) from a pydantic field's constraints."""
    low = high = None
    strict = False
    for item in type(model).model_fields[field].metadata:
        for attr, is_low, is_strict in (("ge", True, False), ("gt", True, True),
                                        ("le", False, False), ("lt", False, True)):
            bound = getattr(item, attr, None)
            if bound is None:
                continue
            if is_low:
                low, strict = float(bound), is_strict
            else:
                high = float(bound) - (1e-3 if is_strict else 0.0)
    return low, high, strict


def _interval(start: float, integer: bool, low: float | None, high: float | None,
              strict_low: bool) -> tuple[float, float]:
    if low is None:
        low = 0.0 if start >= 0 else 4 * start
    elif strict_low:
        low = low + (1 if integer else 1e-3)
    if high is None:
        high = max(4 * start, start + 10)
    return low, max(high, low)


@dataclass(frozen=True)
class _Leaf:
    path: tuple[int | str, ...]
    value: float
    integer: bool
    #: The parameter model holding the field the number belongs to, and that field.
    owner: BaseModel
    field: str


def _leaves(value: Any, path: tuple[int | str, ...], owner: BaseModel,
            field: str) -> Iterator[_Leaf]:
    if isinstance(value, bool) or value is None:
        return
    if isinstance(value, int | float):
        yield _Leaf(path, float(value), isinstance(value, int), owner, field)
    elif isinstance(value, BaseModel):
        for name in type(value).model_fields:
            yield from _leaves(getattr(value, name), (*path, name), value, name)
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            yield from _leaves(item, (*path, i), owner, field)


def all_numeric(spec: PipelineSpec) -> list[NumericParam]:
    """Every set number in the pipeline, in stage order."""
    found: list[NumericParam] = []
    for index, stage in enumerate(spec.stages):
        for leaf in _leaves(stage.params, (), stage.params, ""):
            rel = leaf.path
            if stage.name == "hsv_mask" and rel[0] == "ranges":
                low, high, strict = 0.0, 179.0 if rel[-1] == 0 else 255.0, False
            else:
                low, high, strict = _field_bounds(leaf.owner, leaf.field)
            lo, hi = _interval(leaf.value, leaf.integer, low, high, strict)
            name = format_path(("stages", index, stage.name, *rel))
            found.append(NumericParam((index, *rel), name, leaf.value, lo, hi, leaf.integer))
    return found


def _is_default(param: NumericParam, spec: PipelineSpec) -> bool:
    stage = spec.stages[int(param.path[0])]
    field = next(k for k in reversed(param.path[1:]) if isinstance(k, str))
    makes_mask = "mask" in stage.slots_written() and "mask" not in stage.slots_read()
    if makes_mask:
        at_cap = (stage.name == "hsv_mask" and param.path[-2] == 1 and param.path[-1] != 0
                  and param.start == 255)
        return not at_cap
    return bool(SIZE_FIELD.match(field))


def default_params(spec: PipelineSpec) -> list[NumericParam]:
    return [p for p in all_numeric(spec) if _is_default(p, spec)]


def _short_names(spec: PipelineSpec, param: NumericParam) -> set[str]:
    """`stages[4].enclosing_circle.min_radius_px`, and without `stages[4].` when unique."""
    names = {param.name}
    stage_name = spec.stages[int(param.path[0])].name
    if sum(s.name == stage_name for s in spec.stages) == 1:
        names.add(param.name.split(".", 1)[1])
    return names


def select_params(spec: PipelineSpec, keys: list[str]) -> list[NumericParam]:
    """The parameters `--param` names (a leaf or anything under a path), or the defaults."""
    if not keys:
        chosen = default_params(spec)
        if not chosen:
            numbers = [p.name for p in all_numeric(spec)]
            hint = (f"name the ones to search with --param, e.g. --param {numbers[0]}"
                    if numbers else "it has no numeric parameter at all")
            raise UsageError(f"pipeline {spec.name} has no mask or size parameter to search",
                             hint)
        return chosen
    every = all_numeric(spec)
    chosen = []
    for key in keys:
        key = key.strip()
        matches = [p for p in every
                   if any(n == key or n.startswith(key + ".") or n.startswith(key + "[")
                          for n in _short_names(spec, p))]
        if not matches:
            names = sorted({n for p in every for n in _short_names(spec, p)})
            shown = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
            raise UsageError(
                f"--param {key}: no numeric parameter of {spec.name} there"
                f"{suggest(key, names)}",
                f"numeric ones: {shown}" if names else "the pipeline has no numeric parameter")
        chosen += [p for p in matches if p not in chosen]
    return chosen
