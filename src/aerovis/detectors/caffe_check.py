"""Check that a Caffe .caffemodel holds the weights its .prototxt needs, before OpenCV reads it.

OpenCV copies weights into layers by name and ignores the rest: chuanqi305's MobileNet-SSD
comes as a training model with BatchNorm and Scale layers and as a deploy model with those
folded into the convolutions, and mixing the prototxt of one with the weights of the other
loads without a word and detects nonsense. The layer names, blob counts and output channels
of the two files tell them apart.
"""

from __future__ import annotations

import re
from pathlib import Path

from aerovis.detectors.graphdef import message_fields, packed_varints

#: Layer types that carry learned blobs.
_WEIGHTED = {"Convolution", "Deconvolution", "DepthwiseConvolution", "BatchNorm", "Scale",
             "InnerProduct", "PReLU", "Normalize"}
_LAYER, _NAME, _TYPE, _BLOBS = 100, 1, 2, 7


def caffemodel_blobs(data: bytes) -> dict[str, tuple[str, list[tuple[int, ...]]]]:
    """Layer name -> (type, blob shapes) of a serialised NetParameter (new-style `layer`
    messages; an old V1 model gives an empty dict and is not checked)."""
    layers: dict[str, tuple[str, list[tuple[int, ...]]]] = {}
    for number, _, value in message_fields(data):
        if number != _LAYER or isinstance(value, int):
            continue
        name, kind, shapes = "", "", []
        for field, _, inner in message_fields(value):
            if field == _NAME and not isinstance(inner, int):
                name = bytes(inner).decode("utf-8", "replace")
            elif field == _TYPE and not isinstance(inner, int):
                kind = bytes(inner).decode("utf-8", "replace")
            elif field == _BLOBS and not isinstance(inner, int):
                shapes.append(_blob_shape(inner))
        if shapes:
            layers[name] = (kind, shapes)
    return layers


def _blob_shape(blob: memoryview) -> tuple[int, ...]:
    """A BlobProto's shape: `shape.dim` (field 7), else the legacy num/channels/height/width."""
    legacy = [0, 0, 0, 0]
    for number, _, value in message_fields(blob):
        if number == 7 and not isinstance(value, int):
            dims: list[int] = []
            for dim_field, _wire, dim in message_fields(value):
                if dim_field == 1:
                    dims += [dim] if isinstance(dim, int) else packed_varints(dim)
            return tuple(dims)
        if 1 <= number <= 4 and isinstance(value, int):
            legacy[number - 1] = value
    return tuple(d for d in legacy if d)


def prototxt_layers(text: str) -> list[dict[str, str]]:
    """Name, type, `num_output` and `bias_term` of each `layer { ... }` of a prototxt."""
    layers = []
    for block in _top_level_blocks(text, "layer"):
        def value(key: str, block: str = block) -> str:
            match = re.search(rf"\b{key}\s*:\s*\"?([^\"\s}}]+)", block)
            return match[1] if match else ""
        layers.append({"name": value("name"), "type": value("type"),
                       "num_output": value("num_output"), "bias_term": value("bias_term")})
    return layers


def _top_level_blocks(text: str, key: str) -> list[str]:
    """The bodies of the top-level `key { ... }` blocks (comments removed)."""
    text = re.sub(r"#[^\n]*", "", text)
    blocks, depth, start = [], 0, -1
    for match in re.finditer(r"(\w+)\s*:?\s*\{|\{|\}", text):
        if match[0] == "}":
            depth -= 1
            if depth == 0 and start >= 0:
                blocks.append(text[start:match.start()])
                start = -1
            continue
        if depth == 0 and match[1] == key:
            start = match.end()
        depth += 1
    return blocks


def mismatch(prototxt: Path, caffemodel: Path) -> str | None:
    """How the two files disagree, in one line, or None when they agree (or cannot be
    compared)."""
    try:
        stored = caffemodel_blobs(caffemodel.read_bytes())
    except ValueError:
        return f"{caffemodel.name} is not a Caffe model (its protobuf does not parse)"
    declared = prototxt_layers(prototxt.read_text(encoding="utf-8", errors="replace"))
    if not stored or not declared:
        return None
    names = {layer["name"] for layer in declared}
    extra = [name for name in stored if name not in names]
    if extra:
        kinds = sorted({stored[name][0] for name in extra})
        return (f"{caffemodel.name} has {len(extra)} weighted layers {prototxt.name} does not "
                f"declare ({', '.join(kinds)}; e.g. {extra[0]})")
    missing = [layer["name"] for layer in declared
               if layer["type"] in _WEIGHTED and layer["name"] not in stored]
    if missing:
        return (f"{prototxt.name} declares {len(missing)} weighted layers {caffemodel.name} "
                f"has no weights for (e.g. {missing[0]})")
    for layer in declared:
        if layer["type"] not in ("Convolution", "Deconvolution", "DepthwiseConvolution"):
            continue
        shapes = stored[layer["name"]][1]
        wanted = 1 if layer["bias_term"] == "false" else 2
        if len(shapes) != wanted:
            return (f"layer {layer['name']}: {prototxt.name} wants {wanted} blobs "
                    f"({'with' if wanted == 2 else 'without'} bias), {caffemodel.name} holds "
                    f"{len(shapes)}")
        if layer["num_output"] and shapes[0] and shapes[0][0] != int(layer["num_output"]):
            return (f"layer {layer['name']}: {prototxt.name} wants {layer['num_output']} "
                    f"outputs, {caffemodel.name} holds {shapes[0][0]}")
    return None
