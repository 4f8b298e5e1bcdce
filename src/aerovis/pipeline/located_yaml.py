"""YAML parsing that remembers the line of every value, so errors can point at it.

PyYAML's node tree carries marks; this builds plain Python values from it and a map from key
paths such as ("stages", 2, "morphology", "iterations") to 1-based line numbers. Duplicate
keys, which PyYAML would silently collapse, are refused.

Aliases are expanded, so a few lines of nested aliases (a "billion laughs" document) could
expand to billions of values. The expanded size is counted on the node graph first, without
expanding anything, and a document over `MAX_EXPANDED_NODES` is refused at once; so is one
nested deeper than PyYAML's recursion allows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import yaml

from aerovis.errors import PipelineError

KeyPath = tuple[str | int, ...]

#: Values a pipeline document may hold once its aliases are expanded. The shipped pipelines
#: hold about 100; a hand-written one with long lists stays far below.
MAX_EXPANDED_NODES = 10_000


@dataclass(frozen=True)
class LocatedDocument:
    """A parsed YAML document and the line where each key path starts."""

    value: Any
    lines: dict[KeyPath, int]

    def line_of(self, path: KeyPath) -> int | None:
        """Line of the deepest prefix of `path` that the document has."""
        for end in range(len(path), -1, -1):
            line = self.lines.get(path[:end])
            if line is not None:
                return line
        return None


def parse_located(text: str, filename: str) -> LocatedDocument:
    """Parse one YAML document; raise PipelineError with file:line on bad syntax."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except RecursionError:
        raise PipelineError(f"{filename}: the YAML is nested too deeply",
                            "a pipeline is a short list of stages; check the brackets") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{filename}:{mark.line + 1}:{mark.column + 1}" if mark else filename
        raise PipelineError(
            f"{where}: invalid YAML: {exc.problem or exc.context}",
            "fix the syntax (indentation, colons, brackets)",
        ) from None
    except yaml.YAMLError as exc:
        raise PipelineError(f"{filename}: invalid YAML: {exc}") from None
    if root is None:
        raise PipelineError(f"{filename}: the file is empty", "write a pipeline: version, stages")
    size = expanded_size(root, {}, frozenset())
    if size > MAX_EXPANDED_NODES:
        raise PipelineError(
            f"{filename}: the document expands to more than {MAX_EXPANDED_NODES} values "
            "(nested `*aliases`)",
            "write the values out, or use fewer aliases",
        )
    lines: dict[KeyPath, int] = {}
    value = _build(root, (), lines, filename, yaml.SafeLoader(""), frozenset())
    return LocatedDocument(value=value, lines=lines)


def expanded_size(node: yaml.Node, memo: dict[int, int], open_nodes: frozenset[int]) -> int:
    """How many nodes the document holds once every alias is expanded, counted once per
    distinct node (memoised), so it takes time linear in the text however large the
    expansion; capped just above the limit. A node inside itself is left to `_build`."""
    key = id(node)
    if key in memo:
        return memo[key]
    if key in open_nodes:
        return 1
    inside = open_nodes | {key}
    if isinstance(node, yaml.MappingNode):
        children = [n for pair in node.value for n in pair]
    elif isinstance(node, yaml.SequenceNode):
        children = list(node.value)
    else:
        children = []
    total = 1
    for child in children:
        total += expanded_size(child, memo, inside)
        if total > MAX_EXPANDED_NODES:
            break
    memo[key] = total
    return total


def _build(
    node: yaml.Node, path: KeyPath, lines: dict[KeyPath, int], filename: str,
    loader: yaml.SafeLoader, open_nodes: frozenset[int],
) -> Any:
    lines.setdefault(path, node.start_mark.line + 1)
    if id(node) in open_nodes:
        raise PipelineError(f"{filename}:{node.start_mark.line + 1}: an alias refers to itself",
                            "remove the recursive `*alias`")
    inside = open_nodes | {id(node)}
    if isinstance(node, yaml.MappingNode):
        result: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise PipelineError(
                    f"{filename}:{key_node.start_mark.line + 1}: keys must be plain words"
                )
            # Keys are names: keep them as written, so `on:` is not YAML 1.1's boolean true.
            key = key_node.value
            if key in result:
                raise PipelineError(
                    f"{filename}:{key_node.start_mark.line + 1}: duplicate key {key!r}",
                    "keep one of them",
                )
            lines[(*path, key)] = key_node.start_mark.line + 1
            result[key] = _build(value_node, (*path, key), lines, filename, loader, inside)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [
            _build(item, (*path, index), lines, filename, loader, inside)
            for index, item in enumerate(node.value)
        ]
    try:
        return loader.construct_object(node, deep=True)
    except yaml.YAMLError as exc:
        raise PipelineError(f"{filename}:{node.start_mark.line + 1}: {exc}") from None
