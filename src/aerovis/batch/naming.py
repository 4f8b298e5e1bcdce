"""Output file names in `--out-dir`, one per input, derived from the input's path.

The rule, in order, until every name in the folder is unique:

1. the file or folder name with `.jsonl` for its extension: `flights/a.mp4` -> `a.jsonl`,
   a folder `frames/` -> `frames.jsonl`, a glob's images `shots/*.jpg` -> `shots.jsonl`;
2. for inputs that collide, the whole file name: `a.mp4.jsonl`, `a.mov.jsonl`;
3. then their parent folders in front, one more each round: `day1--a.mp4.jsonl`;
4. and where the path has no more folders, `-2`, `-3`, ... in the order of the inputs' paths.

Inputs that already have a name in the manifest keep it (so a resumed run writes where the
first one did), and names recorded for inputs not in this run are not given to others.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Iterable, Mapping
from pathlib import Path

from aerovis.batch.inputs import InputItem

MANIFEST_NAME = "manifest.jsonl"
SUFFIX = ".jsonl"
#: Joins a parent folder's name to a file name: rarer in real names than `_` or `-`.
PARENT_JOIN = "--"


def _parts(item: InputItem) -> list[str]:
    """The input's path from its own name up through its folders (absolute, symlinks kept)."""
    parts = [part for part in Path(os.path.abspath(item.origin)).parts if part not in ("/", "")]
    return list(reversed(parts)) or ["root"]


def _candidate(item: InputItem, level: int) -> str:
    parts = _parts(item)
    own = parts[0]
    if level == 0:
        stem = own if item.kind == "images" and not Path(own).suffix else Path(own).stem
        name = stem or own
    else:
        depth = min(level - 1, len(parts) - 1)
        name = PARENT_JOIN.join(reversed(parts[: depth + 1]))
    return _safe(name) + SUFFIX


def _safe(name: str) -> str:
    """No hidden names (a leading dot is how temporary files are told apart) and no
    separators."""
    cleaned = name.replace(os.sep, "_").lstrip(".")
    return cleaned or "input"


def _levels_exhausted(item: InputItem, level: int) -> bool:
    return level - 1 >= len(_parts(item)) - 1 and level >= 1


def assign_names(
    items: list[InputItem], recorded: Mapping[str, str], reserved: Iterable[str] = ()
) -> dict[str, str]:
    """Each input's key (`InputItem.key`) to its output's file name in the folder.

    `recorded` maps keys to the names a manifest already gives them; `reserved` are names the
    folder already uses for inputs not in this run."""
    names: dict[str, str] = {}
    taken = {MANIFEST_NAME, *reserved}
    fresh: list[InputItem] = []
    for item in items:
        key = item.key()
        if key in recorded and recorded[key] not in taken:
            names[key] = recorded[key]
            taken.add(recorded[key])
        else:
            fresh.append(item)
    levels = {item.key(): 0 for item in fresh}
    while True:
        groups: dict[str, list[InputItem]] = defaultdict(list)
        for item in fresh:
            groups[_candidate(item, levels[item.key()])].append(item)
        clashes = {name: group for name, group in groups.items()
                   if len(group) > 1 or name in taken}
        if not clashes:
            break
        stuck = True
        for group in clashes.values():
            for item in group:
                if not _levels_exhausted(item, levels[item.key()]):
                    levels[item.key()] += 1
                    stuck = False
        if stuck:
            break
    for item in sorted(fresh, key=lambda i: i.key()):
        base = _candidate(item, levels[item.key()])
        name, number = base, 1
        while name in taken:
            number += 1
            name = f"{base[: -len(SUFFIX)]}-{number}{SUFFIX}"
        names[item.key()] = name
        taken.add(name)
    return names


def partial_name(name: str) -> str:
    """Where an output is written until it is complete: hidden, and never `*.jsonl`."""
    return f".{name}.partial"


def part_name(name: str, chunk: int) -> str:
    """Where one chunk of a split video is written before the chunks are joined."""
    return f".{name}.part{chunk:05d}"
