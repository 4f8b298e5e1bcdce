"""The OpenCV text graph (.pbtxt) for a TensorFlow Object Detection API SSD frozen graph.

`cv2.dnn.readNetFromTensorflow(pb, pbtxt)` cannot run such an export alone: its pre- and
post-processing are TensorArray while-loops. The text graph keeps the feature extractor and the
convolutional box predictors (their weights stay in the .pb, found by node name) and replaces
the rest by OpenCV's SSD layers: PriorBox per feature map and one DetectionOutput. OpenCV's own
`tf_text_graph_ssd.py` does this from the training config with TensorFlow installed; this reads
the anchors, box coder, NMS and preprocessing from the graph's constants instead.

Using the net:
- input: `cv2.dnn.blobFromImage(bgr, 1 / 127.5, (300, 300), (127.5,) * 3, swapRB=True)`, the
  graph's x * 2/255 - 1 on the RGB image resized to the graph's input size (300 x 300 here);
- output: [1, 1, N, 7] rows of [image_id, class_id, confidence, x0, y0, x1, y1], coordinates
  relative to the image but not clipped (clip them to [0, 1], as TensorFlow's ClipToWindow
  does); class 0 is the background, so ids are the label map's (1 = person in a person model).
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import tempfile
from pathlib import Path
from typing import NamedTuple, TypeVar

import numpy as np

from aerovis.detectors.graphdef import (
    DT_FLOAT,
    DT_INT32,
    AttrList,
    AttrValue,
    Node,
    TensorShape,
    read_graphdef,
    to_pbtxt,
)

_FORMAT = 1  # bump when the generated text changes, so cached text graphs are rebuilt

_INPUT = "image_tensor"
_PREPROCESSED = "Preprocessor/sub"  # Sub(Mul(2/255, resized image), 1): the blob replaces it
_RESIZE_SIZE = "Preprocessor/map/while/ResizeImage/stack"
_BOX_CODER_SCALES = "Postprocessor/Decode/truediv{}/y"  # "", _1, _2, _3: y, x, h, w divisors
_IOU_THRESHOLD = ("Postprocessor/BatchMultiClassNonMaxSuppression/map/while/"
                  "MultiClassNonMaxSuppression/non_max_suppression/iou_threshold")
_SCORE_CONVERTER = "Postprocessor/convert_scores"
_LOGIT_SCALE = "Postprocessor/scale_logits/y"
_ANCHOR_SQRT = re.compile(r"MultipleGridAnchorGenerator/Sqrt(?:_(\d+))?")
_KEEP_TOP_K = 100  # the OD API's max_total_detections for its exported SSDs

_CONVOLUTIONS = {"Conv2D", "DepthwiseConv2dNative"}
# Ops of a feature extractor that keep the height and width of their (first) input.
_SAME_SIZE_OPS = {"Add", "AddV2", "BiasAdd", "FusedBatchNorm", "FusedBatchNormV3", "Mul",
                  "Relu", "Relu6", "Sigmoid", "Sub"}
_BACKBONE_OPS = _CONVOLUTIONS | _SAME_SIZE_OPS

_T = TypeVar("_T")


class _Unsupported(ValueError):
    """The graph is not an SSD of the kind this converts (the reason, without the file)."""


class _Predictor(NamedTuple):
    """The box-encoding and class-logit outputs of one feature map's predictor."""

    boxes: str
    classes: str


class _Graph:
    """A GraphDef's nodes by name, looking through Identity nodes to constants."""

    def __init__(self, nodes: list[Node]) -> None:
        self.nodes = nodes
        self.by_name = {node.name: node for node in nodes}
        self.consumers: dict[str, list[Node]] = {}
        for node in nodes:
            for ref in node.inputs:
                self.consumers.setdefault(_base(ref), []).append(node)

    def node(self, ref: str) -> Node:
        node = self.by_name.get(_base(ref))
        if node is None:
            raise _Unsupported(f"node {_base(ref)} is missing")
        return node

    def resolve(self, ref: str) -> str:
        """`ref` with Identity nodes followed back to what produces the value."""
        node = self.by_name.get(_base(ref))
        while node is not None and node.op == "Identity" and node.inputs:
            ref = node.inputs[0]
            node = self.by_name.get(_base(ref))
        return ref

    def const(self, ref: str) -> np.ndarray:
        node = self.node(self.resolve(ref))
        value = node.attrs.get("value")
        if node.op != "Const" or not isinstance(value, np.ndarray):
            raise _Unsupported(f"{node.name} is not a constant")
        return value

    def scalar(self, name: str) -> float:
        value = self.const(name)
        if value.size != 1:
            raise _Unsupported(f"{name} is not a single number")
        return float(value.ravel()[0])


def build_ssd_text_graph(pb_path: Path) -> str:
    """The .pbtxt text that lets OpenCV run the SSD frozen graph `pb_path`.

    ValueError (naming the file) if it is not a GraphDef, or not an OD API SSD with
    convolutional box predictors, sigmoid scores and a square input.
    """
    graph = _Graph(read_graphdef(pb_path))
    try:
        return to_pbtxt(_text_graph_nodes(graph))
    except _Unsupported as exc:
        raise ValueError(f"{pb_path} is not a TensorFlow Object Detection API SSD this can "
                         f"convert: {exc}") from None


def ssd_text_graph(pb_path: Path, cache_dir: Path | None = None) -> Path:
    """The text graph for `pb_path`, built on first use and then read from the cache.

    The cached file is named by the .pb's size and SHA-256, so a changed model gets a new one;
    `cache_dir` defaults to $XDG_CACHE_HOME/aerovis (~/.cache/aerovis).
    """
    target = (cache_dir or _default_cache_dir()) / _cache_name(pb_path)
    if not target.is_file():
        _write_atomically(target, build_ssd_text_graph(pb_path))
    return target


# ----------------------------------------------------------------------------- cache

def _default_cache_dir() -> Path:
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "aerovis"


def _cache_name(pb_path: Path) -> str:
    with pb_path.open("rb") as f:
        digest = hashlib.file_digest(f, "sha256").hexdigest()
    return f"tf-ssd-{pb_path.stat().st_size}-{digest[:16]}-v{_FORMAT}.pbtxt"


def _write_atomically(path: Path, text: str) -> None:
    """Write via a temporary file and a rename, so a reader never sees a partial file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, temp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="ascii") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temp, path)
    except BaseException:
        Path(temp).unlink(missing_ok=True)
        raise


# ----------------------------------------------------------------------------- the graph

def _text_graph_nodes(graph: _Graph) -> list[Node]:
    predictors = _predictors(graph)
    size = _input_size(graph)
    _check_preprocessing(graph)
    backbone = _backbone(graph, predictors)
    centre_taps = _patch_1x1_depthwise(graph, backbone, _feature_map_sizes(graph, backbone, size))
    placeholder = Node(_INPUT, "Placeholder", attrs={
        "dtype": DT_FLOAT, "shape": TensorShape((-1, size, size, 3))})
    return [placeholder, *centre_taps, *backbone, *_head(graph, predictors, size)]


def _predictors(graph: _Graph) -> list[_Predictor]:
    """The box predictors, one per feature map from the finest, as the OD API names them."""
    predictors = []
    while f"BoxPredictor_{len(predictors)}/BoxEncodingPredictor/BiasAdd" in graph.by_name:
        prefix = f"BoxPredictor_{len(predictors)}"
        predictors.append(_Predictor(f"{prefix}/BoxEncodingPredictor/BiasAdd",
                                     f"{prefix}/ClassPredictor/BiasAdd"))
    if not predictors:
        raise _Unsupported("no BoxPredictor_<i>/BoxEncodingPredictor/BiasAdd nodes (the "
                           "convolutional box predictors of an SSD)")
    for predictor in predictors:
        graph.node(predictor.classes)  # raises if a class predictor is missing
    return predictors


def _input_size(graph: _Graph) -> int:
    """The side of the square image the preprocessor resizes to."""
    height, width = (int(v) for v in graph.const(_RESIZE_SIZE).ravel()[:2])
    if height != width:
        raise _Unsupported(f"a {width}x{height} input (only square inputs are supported)")
    return height


def _check_preprocessing(graph: _Graph) -> None:
    """The blob's scaling (documented above) must match the x * 2/255 - 1 the graph does."""
    sub = graph.node(_PREPROCESSED)
    scale = _constant_operand(graph, graph.node(graph.resolve(sub.inputs[0])))
    offset = _constant_operand(graph, sub)
    if not (math.isclose(scale, 2 / 255, rel_tol=1e-6) and math.isclose(offset, 1.0)):
        raise _Unsupported(f"preprocessing x * {scale:g} - {offset:g}, not x * 2/255 - 1")


def _backbone(graph: _Graph, predictors: list[_Predictor]) -> list[Node]:
    """Copies of the nodes the predictors compute from the preprocessed image, in graph order.

    Constants are left out (OpenCV reads them from the .pb), Identity nodes and control
    inputs dropped, and the preprocessed image becomes the input placeholder.
    """
    keep: set[str] = set()
    todo = [ref for predictor in predictors for ref in predictor]
    while todo:
        node = graph.node(graph.resolve(todo.pop()))
        if node.name in keep or node.name == _PREPROCESSED or node.op == "Const":
            continue
        if node.op == "Placeholder":
            raise _Unsupported(f"the predictors read the input {node.name} not through "
                               f"{_PREPROCESSED}")
        keep.add(node.name)
        todo += [ref for ref in node.inputs if not ref.startswith("^")]
    return [_copy(graph, node) for node in graph.nodes if node.name in keep]


def _copy(graph: _Graph, node: Node) -> Node:
    """`node` for the text graph: inputs past Identity nodes, no control inputs or "_" attrs."""
    inputs = [graph.resolve(ref) for ref in node.inputs if not ref.startswith("^")]
    inputs = [_INPUT if _base(ref) == _PREPROCESSED else ref for ref in inputs]
    attrs = {key: value for key, value in node.attrs.items() if not key.startswith("_")}
    return Node(node.name, node.op, inputs, attrs)


def _feature_map_sizes(graph: _Graph, nodes: list[Node], size: int) -> dict[str, tuple[int, int]]:
    """Height and width of each node's output, from the input size through the convolutions."""
    sizes = {_INPUT: (size, size)}
    for node in nodes:
        if node.op not in _BACKBONE_OPS:
            raise _Unsupported(f"{node.name}: {node.op} in the feature extractor")
        source = next((sizes[_base(ref)] for ref in node.inputs if _base(ref) in sizes), None)
        if source is None:  # graph order is topological in exported graphs
            raise _Unsupported(f"{node.name} comes before its inputs")
        is_conv = node.op in _CONVOLUTIONS
        sizes[node.name] = _conv_output_size(graph, node, source) if is_conv else source
    return sizes


def _conv_output_size(graph: _Graph, node: Node, size: tuple[int, int]) -> tuple[int, int]:
    if node.attrs.get("data_format", b"NHWC") != b"NHWC":
        raise _Unsupported(f"{node.name}: only NHWC convolutions are supported")
    kh, kw = graph.const(node.inputs[1]).shape[:2]
    sh, sw = _spatial(node, "strides")
    rh, rw = _spatial(node, "dilations")
    padding = _attr(node, "padding", bytes)
    if padding == b"SAME":
        return -(-size[0] // sh), -(-size[1] // sw)
    if padding == b"VALID":
        return (size[0] - (kh - 1) * rh - 1) // sh + 1, (size[1] - (kw - 1) * rw - 1) // sw + 1
    raise _Unsupported(f"{node.name}: padding {padding!r}")


def _patch_1x1_depthwise(graph: _Graph, nodes: list[Node],
                         sizes: dict[str, tuple[int, int]]) -> list[Node]:
    """Work around OpenCV 4.14 computing depthwise convolutions wrongly on 1x1 feature maps.

    Its DepthwiseConv2dNative with a k x k kernel (k > 1) on a single-pixel input reads outside
    that pixel. SSDLite's last box predictors run on a 1x1 map, and there OpenCV's box encodings
    were off by up to 0.8 and the logits by 0.4 (against a NumPy evaluation of the graph).
    With SAME padding only the kernel's centre tap, at (k - 1) // 2 (TensorFlow pads the
    smaller half first), meets the pixel, so a 1x1 kernel holding that tap computes exactly the
    same, and OpenCV gets 1x1 kernels right. The affected nodes in `nodes` are changed to read
    such kernels; returns their new Const nodes.
    """
    centre_taps = []
    for node in nodes:
        if node.op != "DepthwiseConv2dNative" or sizes[_base(node.inputs[0])] != (1, 1):
            continue
        weights = graph.const(node.inputs[1])
        kh, kw = weights.shape[:2]
        if (kh, kw) == (1, 1):
            continue
        if _attr(node, "padding", bytes) != b"SAME" or _spatial(node, "dilations") != (1, 1):
            raise _Unsupported(f"{node.name}: a {kh}x{kw} depthwise convolution on a 1x1 map "
                               "that is not SAME-padded and undilated")
        tap = np.array(weights[(kh - 1) // 2, (kw - 1) // 2][None, None], dtype=np.float32)
        name = f"{node.name}/centre_tap"
        centre_taps.append(Node(name, "Const", attrs={"dtype": DT_FLOAT, "value": tap}))
        node.inputs[1] = name
    return centre_taps


# ----------------------------------------------------------------------------- SSD head

def _head(graph: _Graph, predictors: list[_Predictor], size: int) -> list[Node]:
    """Flattened box and class outputs, sigmoid scores, priors and DetectionOutput."""
    anchors = _anchors(graph, len(predictors))
    num_classes = _num_classes(graph, predictors, anchors)
    _check_scores(graph)
    nodes = [Node("head/axis", "Const", attrs={"dtype": DT_INT32,
                                              "value": np.array([-1], dtype=np.int32)})]
    nodes += _flatten_concat("head/boxes", [p.boxes for p in predictors])
    nodes += _flatten_concat("head/logits", [p.classes for p in predictors])
    nodes.append(Node("head/scores", "Sigmoid", ["head/logits"]))
    nodes += _priors(graph, predictors, anchors, size)
    nodes.append(Node("detection_out", "DetectionOutput",
                      ["head/boxes", "head/scores", "head/priors"], {
                          "num_classes": num_classes,
                          "share_location": True,
                          "background_label_id": 0,
                          "nms_threshold": graph.scalar(_IOU_THRESHOLD),
                          "top_k": -1,  # TensorFlow runs NMS over all anchors
                          "keep_top_k": _KEEP_TOP_K,
                          "code_type": b"CENTER_SIZE",
                          "confidence_threshold": 0.01,
                          "loc_pred_transposed": True,  # TensorFlow's [y, x, h, w] order
                      }))
    return nodes


def _anchors(graph: _Graph, layers: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per feature map, the anchors' scales and aspect ratios, from the anchor generator.

    For each map it computes Sqrt(aspect ratios) and RealDiv(scales, that square root).
    """
    found: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for node in graph.nodes:
        match = _ANCHOR_SQRT.fullmatch(node.name)
        if node.op != "Sqrt" or match is None:
            continue
        ratios = graph.const(node.inputs[0]).astype(np.float64).ravel()
        divs = [c for c in graph.consumers.get(node.name, [])
                if c.op == "RealDiv" and _base(c.inputs[1]) == node.name]
        if not divs:
            raise _Unsupported(f"no anchor scales divided by {node.name}")
        scales = np.broadcast_to(graph.const(divs[0].inputs[0]), ratios.shape)
        found[int(match.group(1) or 0)] = (scales.astype(np.float64), ratios)
    if sorted(found) != list(range(layers)):
        raise _Unsupported(f"anchors for {len(found)} feature maps (MultipleGridAnchorGenerator"
                           f"/Sqrt nodes), predictors for {layers}")
    return [found[i] for i in range(layers)]


def _num_classes(graph: _Graph, predictors: list[_Predictor],
                 anchors: list[tuple[np.ndarray, np.ndarray]]) -> int:
    """Classes including the background, checked against every predictor's channels."""
    counts = set()
    for predictor, (_, ratios) in zip(predictors, anchors, strict=True):
        per_location = len(ratios)
        if _channels(graph, predictor.boxes) != 4 * per_location:
            raise _Unsupported(f"{predictor.boxes} does not give 4 numbers for each of "
                               f"{per_location} anchors")
        classes, rest = divmod(_channels(graph, predictor.classes), per_location)
        if rest:
            raise _Unsupported(f"{predictor.classes} does not fit {per_location} anchors")
        counts.add(classes)
    if len(counts) != 1:
        raise _Unsupported(f"predictors disagree on the number of classes: {sorted(counts)}")
    return counts.pop()


def _channels(graph: _Graph, bias_add: str) -> int:
    """Output channels of the convolution feeding `bias_add`."""
    conv = graph.node(graph.resolve(graph.node(bias_add).inputs[0]))
    if conv.op not in _CONVOLUTIONS:
        raise _Unsupported(f"{bias_add} does not follow a convolution")
    shape = graph.const(conv.inputs[1]).shape  # [h, w, in, out] or [h, w, in, multiplier]
    return int(shape[-1] * (shape[-2] if conv.op == "DepthwiseConv2dNative" else 1))


def _check_scores(graph: _Graph) -> None:
    converter = graph.node(_SCORE_CONVERTER).op
    if converter != "Sigmoid":
        raise _Unsupported(f"{converter} scores (only Sigmoid is supported)")
    if not math.isclose(graph.scalar(_LOGIT_SCALE), 1.0):
        raise _Unsupported(f"logits scaled by {graph.scalar(_LOGIT_SCALE):g}")


def _flatten_concat(name: str, refs: list[str]) -> list[Node]:
    """Each output flattened (NHWC order, as the priors are laid out), then concatenated."""
    flats = [Node(f"{name}_flatten_{i}", "Flatten", [ref]) for i, ref in enumerate(refs)]
    concat = Node(name, "ConcatV2", [f.name for f in flats] + ["head/axis"], {"N": len(flats)})
    return [*flats, concat]


def _priors(graph: _Graph, predictors: list[_Predictor],
            anchors: list[tuple[np.ndarray, np.ndarray]], size: int) -> list[Node]:
    """One PriorBox per feature map, sized as the graph's anchors, and their concatenation."""
    # The box coder divides the encoded y, x, h, w by these; OpenCV multiplies x, y, w, h by
    # its variances.
    ty, tx, th, tw = (graph.scalar(_BOX_CODER_SCALES.format(s)) for s in ("", "_1", "_2", "_3"))
    variance = np.array([1 / tx, 1 / ty, 1 / tw, 1 / th], dtype=np.float32)
    nodes = []
    for i, (predictor, (scales, ratios)) in enumerate(zip(predictors, anchors, strict=True)):
        nodes.append(Node(f"head/priorbox_{i}", "PriorBox", [predictor.boxes, _INPUT], {
            "flip": False,
            "clip": False,
            # OpenCV reads these three as float tensors, not as lists.
            "width": (scales * np.sqrt(ratios) * size).astype(np.float32),
            "height": (scales / np.sqrt(ratios) * size).astype(np.float32),
            "variance": variance,
        }))
    names = [node.name for node in nodes]
    nodes.append(Node("head/priors", "ConcatV2", [*names, "head/axis"], {"N": len(names)}))
    return nodes


# ----------------------------------------------------------------------------- helpers

def _base(ref: str) -> str:
    """The node name of an input reference ("^name", "name:1" -> "name")."""
    return ref.lstrip("^").split(":")[0]


def _constant_operand(graph: _Graph, node: Node) -> float:
    """The scalar constant among the inputs of a binary op such as Preprocessor/mul."""
    for ref in node.inputs:
        if graph.node(graph.resolve(ref)).op == "Const":
            return graph.scalar(ref)
    raise _Unsupported(f"{node.name} has no constant operand")


def _spatial(node: Node, key: str) -> tuple[int, int]:
    """The height and width entries of an NHWC convolution's strides or dilations (default 1)."""
    values = node.attrs.get(key, AttrList(i=(1, 1, 1, 1)))
    if not isinstance(values, AttrList) or len(values.i) != 4:
        raise _Unsupported(f"{node.name}: attribute {key} is not four integers")
    return values.i[1], values.i[2]


def _attr(node: Node, key: str, kind: type[_T]) -> _T:
    value: AttrValue = node.attrs.get(key)
    if not isinstance(value, kind):
        raise _Unsupported(f"{node.name}: attribute {key} is missing or not {kind.__name__}")
    return value

