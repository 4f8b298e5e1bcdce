"""Check that a Darknet .weights file belongs to its .cfg before OpenCV reads it.

OpenCV's Darknet importer reads the weights in order and accepts a file that is too short or
too long: a cfg with another class count or a different network then "loads" and detects
nonsense. The number of floats the cfg needs is countable from its layers.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np


def _sections(cfg_text: str) -> list[tuple[str, dict[str, str]]]:
    sections: list[tuple[str, dict[str, str]]] = []
    for raw in cfg_text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        header = re.fullmatch(r"\[(\w+)\]", line)
        if header:
            sections.append((header[1], {}))
        elif "=" in line and sections:
            key, value = line.split("=", 1)
            sections[-1][1][key.strip()] = value.strip()
    return sections


def expected_weight_count(cfg_path: Path) -> int | None:
    """Floats the cfg's layers need, or None for layer types this check does not know."""
    sections = _sections(cfg_path.read_text(encoding="utf-8", errors="replace"))
    if not sections or sections[0][0] not in ("net", "network"):
        return None
    channels = [int(sections[0][1].get("channels", 3))]  # channels[i + 1]: output of layer i
    total = 0
    for kind, options in sections[1:]:
        previous = channels[-1]
        if kind == "convolutional":
            filters, size = int(options["filters"]), int(options.get("size", 1))
            groups = int(options.get("groups", 1))
            norm = int(options.get("batch_normalize", 0))
            total += filters * (previous // groups) * size * size + filters * (4 if norm else 1)
            channels.append(filters)
        elif kind == "route":
            layers = [int(v) for v in options["layers"].split(",")]
            current = len(channels) - 1
            width = sum(channels[(layer if layer >= 0 else current + layer) + 1]
                        for layer in layers)
            channels.append(width // int(options.get("groups", 1)))
        elif kind in ("shortcut", "maxpool", "upsample", "dropout", "yolo", "region", "avgpool",
                      "reorg", "scale_channels", "sam"):
            channels.append(previous)
        else:
            return None
    return total


def weights_in_file(weights_path: Path) -> int:
    """Floats stored after the Darknet header (version, then images seen)."""
    with weights_path.open("rb") as handle:
        major, minor, _ = np.fromfile(handle, np.int32, 3)
        seen_bytes = 8 if major * 10 + minor >= 2 else 4
    header = 12 + seen_bytes
    return (weights_path.stat().st_size - header) // 4


def mismatch(cfg_path: Path, weights_path: Path) -> str | None:
    """A one-line description of how the files disagree, or None when they agree (or the
    cfg has layers this check cannot count)."""
    needed = expected_weight_count(cfg_path)
    if needed is None:
        return None
    stored = weights_in_file(weights_path)
    if stored == needed:
        return None
    return (f"{cfg_path.name} needs {needed} weights but {weights_path.name} holds {stored}")
