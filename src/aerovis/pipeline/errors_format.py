"""Turn pydantic validation errors into one line that names the key path and the fix."""

from __future__ import annotations

import difflib
from typing import Any, get_args

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from aerovis.pipeline.located_yaml import KeyPath


def format_path(path: KeyPath) -> str:
    """`("stages", 2, "morphology", "iterations")` -> `stages[2].morphology.iterations`."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def suggest(word: str, choices: list[str]) -> str:
    """A 'did you mean' clause when a close choice exists, else ''."""
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _describe(error: ErrorDetails, valid_keys: list[str]) -> tuple[KeyPath, str]:
    """The key path an error belongs to and what to say about it."""
    loc: KeyPath = tuple(error["loc"])
    kind = error["type"]
    ctx: dict[str, Any] = dict(error.get("ctx") or {})
    got = error.get("input")
    if kind == "extra_forbidden":
        key = str(loc[-1])
        if not valid_keys:
            return loc[:-1], f"unknown key {key!r}: this takes no parameters (write `{{}}`)"
        return loc[:-1], (
            f"unknown key {key!r}{suggest(key, valid_keys)}; valid keys: {', '.join(valid_keys)}"
        )
    if kind == "missing":
        return loc, "is required"
    bounds = {
        "greater_than_equal": (">=", "ge"),
        "greater_than": (">", "gt"),
        "less_than_equal": ("<=", "le"),
        "less_than": ("<", "lt"),
    }
    if kind in bounds:
        sign, name = bounds[kind]
        return loc, f"must be {sign} {ctx[name]} (got {got!r})"
    if kind == "literal_error":
        return loc, f"must be one of {ctx['expected']} (got {got!r})"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return loc, f"must be a whole number (got {got!r})"
    if kind in ("float_type", "float_parsing"):
        return loc, f"must be a number (got {got!r})"
    if kind in ("string_type", "bool_type", "list_type", "dict_type", "model_type"):
        wanted = {"string_type": "text", "bool_type": "true or false", "list_type": "a list",
                  "dict_type": "a mapping", "model_type": "a mapping"}[kind]
        return loc, f"must be {wanted} (got {got!r})"
    if kind in ("too_short", "too_long"):
        most_least = "at least" if kind == "too_short" else "at most"
        count = ctx.get("min_length" if kind == "too_short" else "max_length")
        return loc, f"must have {most_least} {count} items (got {got!r})"
    if kind == "string_pattern_mismatch":
        return loc, f"must match {ctx['pattern']} (got {got!r})"
    if kind == "value_error":
        return loc, str(ctx.get("error", error["msg"]))
    # Union members report one error each; the first message is the informative one.
    return loc, f"{error['msg'][0].lower()}{error['msg'][1:]} (got {got!r})"


def keys_at(model: type[BaseModel], path: KeyPath) -> list[str]:
    """The keys of the (possibly nested) model that `path` leads to inside `model`: an
    unknown key in `intensity_mask.dark` must be told the keys of `dark`, not the stage's.
    List items are stepped through; where the path leaves the models, the last one's keys."""
    current = model
    for part in path:
        if isinstance(part, int):
            continue
        field = current.model_fields.get(str(part))
        nested = model_in(field.annotation) if field is not None else None
        if nested is None:
            break
        current = nested
    return list(current.model_fields)


def model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model an annotation holds (itself, or inside Optional / list / union)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = model_in(arg)
        if found is not None:
            return found
    return None


def describe_validation(
    exc: ValidationError, model: type[BaseModel]
) -> tuple[KeyPath, str, int]:
    """The first error's key path (relative to the model) and message, and how many more."""
    errors = exc.errors(include_url=False)
    first = errors[0]
    path, message = _describe(first, keys_at(model, tuple(first["loc"])[:-1]))
    return path, message, len(errors) - 1
