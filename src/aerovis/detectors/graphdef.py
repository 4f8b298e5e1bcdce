"""Read a TensorFlow GraphDef (.pb) into plain Python data; write nodes in the text format.

Reading a frozen graph needs neither TensorFlow nor the protobuf package: its wire format is
small enough to decode here. Only what OpenCV's importer uses is kept: each node's name, op,
inputs and attributes (strings, ints, floats, bools, types, shapes, tensors and lists of them).
Constant tensors become numpy arrays; those stored as raw bytes (the weights) are read-only
views of the file's contents, not copies.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, TypeAlias

import numpy as np

_VARINT, _I64, _LEN, _I32 = 0, 1, 2, 5  # protobuf wire types

# TensorFlow's DataType enum, by value (types.proto); a reference type adds 100.
_DTYPE_NAMES = (
    "DT_INVALID", "DT_FLOAT", "DT_DOUBLE", "DT_INT32", "DT_UINT8", "DT_INT16", "DT_INT8",
    "DT_STRING", "DT_COMPLEX64", "DT_INT64", "DT_BOOL", "DT_QINT8", "DT_QUINT8", "DT_QINT32",
    "DT_BFLOAT16", "DT_QINT16", "DT_QUINT16", "DT_UINT16", "DT_COMPLEX128", "DT_HALF",
    "DT_RESOURCE", "DT_VARIANT", "DT_UINT32", "DT_UINT64",
)
_DT_STRING, _DT_HALF = 7, 19
_NUMPY_DTYPES = {1: "<f4", 2: "<f8", 3: "<i4", 4: "u1", 5: "<i2", 6: "i1", 9: "<i8", 10: "?",
                 17: "<u2", 19: "<f2", 22: "<u4", 23: "<u8"}
# GraphDef fields: node, library, version (deprecated), versions, debug_info.
_GRAPH_FIELDS = {1: _LEN, 2: _LEN, 3: _VARINT, 4: _LEN, 5: _LEN}


@dataclass(frozen=True, slots=True)
class DType:
    """A TensorFlow DataType value (its own class, so it is not taken for an int attribute)."""

    value: int

    @property
    def name(self) -> str:
        """The enum name, e.g. "DT_FLOAT" (the number itself for a value this does not know)."""
        base, suffix = (self.value - 100, "_REF") if self.value > 100 else (self.value, "")
        known = 0 <= base < len(_DTYPE_NAMES)
        return _DTYPE_NAMES[base] + suffix if known else str(self.value)


DT_FLOAT = DType(1)
DT_INT32 = DType(3)


@dataclass(frozen=True, slots=True)
class TensorShape:
    """A shape attribute: sizes (-1 where unknown), or None when even the rank is unknown."""

    dims: tuple[int, ...] | None


@dataclass(frozen=True, slots=True)
class AttrList:
    """A list attribute (e.g. a convolution's strides in `i`)."""

    s: tuple[bytes, ...] = ()
    i: tuple[int, ...] = ()
    f: tuple[float, ...] = ()
    b: tuple[bool, ...] = ()
    type: tuple[DType, ...] = ()
    shape: tuple[TensorShape, ...] = ()
    tensor: tuple[np.ndarray, ...] = ()


# One attribute's value; None for the kinds this does not decode (functions, placeholders).
AttrValue: TypeAlias = (
    bytes | int | float | bool | DType | TensorShape | np.ndarray | AttrList | None
)


@dataclass
class Node:
    """One NodeDef: inputs are "name", "name:k" (k-th output) or "^name" (control input)."""

    name: str
    op: str
    inputs: list[str] = field(default_factory=list)
    attrs: dict[str, AttrValue] = field(default_factory=dict)


def read_graphdef(path: Path) -> list[Node]:
    """The nodes of the GraphDef in `path`; ValueError naming the file if it is not one."""
    try:
        return parse_graphdef(path.read_bytes())
    except ValueError as exc:
        raise ValueError(f"{path} is not a TensorFlow GraphDef (.pb): {exc}") from None


def parse_graphdef(data: bytes) -> list[Node]:
    """The nodes of a serialised GraphDef; ValueError if the bytes are not one."""
    nodes = []
    for f in _fields(memoryview(data)):
        if _GRAPH_FIELDS.get(f.number) != f.wire:
            raise ValueError(f"unexpected field {f.number} (wire type {f.wire}) in a GraphDef")
        if f.number == 1:
            nodes.append(_node(f.data()))
    if not nodes:
        raise ValueError("it has no nodes")
    return nodes


# ----------------------------------------------------------------------------- wire format

class _Field(NamedTuple):
    """One field of a message: a varint, or the bytes of a fixed or length-delimited one."""

    number: int
    wire: int
    value: int | memoryview

    def data(self) -> memoryview:
        if isinstance(self.value, int):
            raise ValueError(f"field {self.number} holds a varint where bytes were expected")
        return self.value

    def text(self) -> str:
        try:
            return bytes(self.data()).decode()
        except UnicodeDecodeError:
            raise ValueError(f"field {self.number} is not UTF-8 text") from None

    def integer(self, signed: bool = True) -> int:
        if not isinstance(self.value, int):
            raise ValueError(f"field {self.number} holds bytes where a varint was expected")
        return _signed(self.value) if signed else self.value

    def float32(self) -> float:
        if self.wire != _I32:
            raise ValueError(f"field {self.number} is not a float")
        return _floats(self)[0]


def _varint(buf: memoryview, pos: int) -> tuple[int, int]:
    """The varint at `pos` and the position after it."""
    result = shift = 0
    while pos < len(buf) and shift < 70:
        byte = buf[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if byte < 0x80:
            return result, pos
        shift += 7
    raise ValueError("truncated or overlong varint")


def _fields(buf: memoryview) -> Iterator[_Field]:
    """The fields of one serialised message, in order."""
    pos, end = 0, len(buf)
    while pos < end:
        key, pos = _varint(buf, pos)
        number, wire = key >> 3, key & 7
        if number == 0:
            raise ValueError("field number 0")
        value: int | memoryview
        if wire == _VARINT:
            value, pos = _varint(buf, pos)
        elif wire in (_I64, _I32, _LEN):
            if wire == _LEN:
                size, pos = _varint(buf, pos)
            else:
                size = 8 if wire == _I64 else 4
            if pos + size > end:
                raise ValueError(f"field {number} runs past the end of its message")
            value, pos = buf[pos:pos + size], pos + size
        else:
            raise ValueError(f"unsupported wire type {wire}")
        yield _Field(number, wire, value)


def _signed(value: int) -> int:
    """A varint read as int64 (negative int32/int64 values are sign-extended to 64 bits)."""
    return value - (1 << 64) if value >= 1 << 63 else value


def _varints(f: _Field, signed: bool = True) -> list[int]:
    """A repeated integer field's values, packed or not."""
    if f.wire == _VARINT:
        return [f.integer(signed)]
    data, values, pos = f.data(), [], 0
    while pos < len(data):
        value, pos = _varint(data, pos)
        values.append(_signed(value) if signed else value)
    return values


def _floats(f: _Field, itemsize: int = 4) -> list[float]:
    """A repeated float (or, with itemsize 8, double) field's values, packed or not."""
    data = f.data()
    if len(data) % itemsize:
        raise ValueError(f"field {f.number}: {len(data)} bytes of {itemsize}-byte floats")
    return np.frombuffer(data, dtype=f"<f{itemsize}").tolist()


# ----------------------------------------------------------------------------- messages

def _node(buf: memoryview) -> Node:
    node = Node("", "")
    for f in _fields(buf):
        if f.number == 1:
            node.name = f.text()
        elif f.number == 2:
            node.op = f.text()
        elif f.number == 3:
            node.inputs.append(f.text())
        elif f.number == 5:
            key, value = _attr_entry(f.data())
            node.attrs[key] = value
    if not node.name or not node.op:
        raise ValueError("a node without a name or an op")
    return node


def _attr_entry(buf: memoryview) -> tuple[str, AttrValue]:
    """One entry of NodeDef.attr (a map<string, AttrValue>)."""
    key, value = "", None
    for f in _fields(buf):
        if f.number == 1:
            key = f.text()
        elif f.number == 2:
            value = _attr_value(f.data())
    return key, value


def _attr_value(buf: memoryview) -> AttrValue:
    for f in _fields(buf):  # a oneof: the first field is the value
        if f.number == 1:
            return _attr_list(f.data())
        if f.number == 2:
            return bytes(f.data())
        if f.number == 3:
            return f.integer()
        if f.number == 4:
            return f.float32()
        if f.number == 5:
            return bool(f.integer())
        if f.number == 6:
            return DType(f.integer())
        if f.number == 7:
            return _shape(f.data())
        if f.number == 8:
            return _tensor(f.data())
    return None


def _attr_list(buf: memoryview) -> AttrList:
    values: dict[str, list] = {"s": [], "i": [], "f": [], "b": [], "type": [], "shape": [],
                               "tensor": []}
    for f in _fields(buf):
        if f.number == 2:
            values["s"].append(bytes(f.data()))
        elif f.number == 3:
            values["i"] += _varints(f)
        elif f.number == 4:
            values["f"] += _floats(f)
        elif f.number == 5:
            values["b"] += [bool(v) for v in _varints(f)]
        elif f.number == 6:
            values["type"] += [DType(v) for v in _varints(f)]
        elif f.number == 7:
            values["shape"].append(_shape(f.data()))
        elif f.number == 8:
            values["tensor"].append(_tensor(f.data()))
    return AttrList(**{kind: tuple(items) for kind, items in values.items()})


def _shape(buf: memoryview) -> TensorShape:
    dims = []
    for f in _fields(buf):
        if f.number == 2:  # Dim: size = 1, name = 2
            dims.append(next((d.integer() for d in _fields(f.data()) if d.number == 1), 0))
        elif f.number == 3 and f.integer():  # unknown_rank
            return TensorShape(None)
    return TensorShape(tuple(dims))


def _tensor(buf: memoryview) -> np.ndarray:
    """A TensorProto as an array (numeric types, and strings as an object array of bytes)."""
    dtype, shape, content = 0, TensorShape(()), None
    values: list[_Field] = []
    for f in _fields(buf):
        if f.number == 1:
            dtype = f.integer()
        elif f.number == 2:
            shape = _shape(f.data())
        elif f.number == 4:
            content = f.data()
        elif f.number in (5, 6, 7, 8, 10, 11, 13, 16, 17):  # the typed *_val fields
            values.append(f)
    if shape.dims is None or any(d < 0 for d in shape.dims):
        raise ValueError("a constant tensor of unknown shape")
    if dtype == _DT_STRING:
        array = np.array([bytes(f.data()) for f in values if f.number == 8], dtype=object)
    elif dtype not in _NUMPY_DTYPES:
        raise ValueError(f"a constant tensor of unsupported type {DType(dtype).name}")
    elif content is not None:
        array = _from_content(content, np.dtype(_NUMPY_DTYPES[dtype]))
    else:
        array = _from_values(values, dtype)
    return _filled(array, shape.dims, exact=content is not None)


def _from_content(content: memoryview, dtype: np.dtype) -> np.ndarray:
    if len(content) % dtype.itemsize:
        raise ValueError(f"{len(content)} bytes of tensor content for {dtype.itemsize}-byte items")
    return np.frombuffer(content, dtype=dtype)


def _from_values(values: list[_Field], dtype: int) -> np.ndarray:
    """The values of the typed *_val fields (a small tensor, or one value to splat)."""
    numbers: list[float | int] = []
    for f in values:
        if f.number in (5, 6):
            numbers += _floats(f, 4 if f.number == 5 else 8)
        elif f.number != 8:
            numbers += _varints(f, signed=f.number in (7, 10))
    try:
        if dtype == _DT_HALF:  # half_val holds the float16 bit patterns
            return np.array(numbers, dtype=np.uint16).view(np.float16)
        return np.array(numbers, dtype=np.dtype(_NUMPY_DTYPES[dtype]))
    except OverflowError:
        raise ValueError(f"tensor values out of range for {DType(dtype).name}") from None


def _filled(array: np.ndarray, dims: tuple[int, ...], exact: bool) -> np.ndarray:
    """`array` in shape `dims`; as in TensorFlow, missing values repeat the last one (or are 0)."""
    count = int(np.prod(dims, dtype=np.int64))
    if array.size < count and not exact:
        fill = array[-1] if array.size else array.dtype.type(0)
        array = np.concatenate([array, np.full(count - array.size, fill, dtype=array.dtype)])
    if array.size != count:
        raise ValueError(f"a tensor of shape {list(dims)} with {array.size} values")
    return array.reshape(dims)


# ----------------------------------------------------------------------------- text format

def to_pbtxt(nodes: Iterable[Node]) -> str:
    """The nodes as a text-format GraphDef, as `cv2.dnn.readNetFromTensorflow(pb, pbtxt)` reads."""
    return "".join(_node_text(node) for node in nodes)


def _node_text(node: Node) -> str:
    lines = [f"node {{\n  name: {_quote(node.name)}\n  op: {_quote(node.op)}\n"]
    lines += [f"  input: {_quote(ref)}\n" for ref in node.inputs]
    for key in sorted(node.attrs):
        try:
            value = _value_text(node.attrs[key])
        except ValueError as exc:
            raise ValueError(f"node {node.name}, attribute {key}: {exc}") from None
        lines.append(f"  attr {{ key: {_quote(key)} value {{ {value} }} }}\n")
    lines.append("}\n")
    return "".join(lines)


def _value_text(value: AttrValue) -> str:
    """An AttrValue's fields ("i: 3", "list { ... }", ...); bool before int, as bool is an int."""
    if isinstance(value, bytes):
        return f"s: {_quote(value)}"
    if isinstance(value, bool):
        return f"b: {_bool_text(value)}"
    if isinstance(value, int):
        return f"i: {value}"
    if isinstance(value, float):
        return f"f: {value!r}"
    if isinstance(value, DType):
        return f"type: {value.name}"
    if isinstance(value, TensorShape):
        return f"shape {{ {_shape_text(value)}}}"
    if isinstance(value, np.ndarray):
        return _tensor_text(value)
    if isinstance(value, AttrList):
        return f"list {{ {_list_text(value)}}}"
    raise ValueError("a kind of value this cannot write")


def _list_text(value: AttrList) -> str:
    parts = [f"s: {_quote(s)}" for s in value.s]
    parts += [f"i: {i}" for i in value.i]
    parts += [f"f: {f!r}" for f in value.f]
    parts += [f"b: {_bool_text(b)}" for b in value.b]
    parts += [f"type: {t.name}" for t in value.type]
    parts += [f"shape {{ {_shape_text(s)}}}" for s in value.shape]
    parts += [_tensor_text(t) for t in value.tensor]
    return "".join(f"{part} " for part in parts)


def _shape_text(shape: TensorShape) -> str:
    if shape.dims is None:
        return "unknown_rank: true "
    return "".join(f"dim {{ size: {size} }} " for size in shape.dims)


# (kind, itemsize) of the arrays this writes -> DataType name and TensorProto value field.
_TENSOR_FIELDS = {("f", 4): ("DT_FLOAT", "float_val"), ("f", 8): ("DT_DOUBLE", "double_val"),
                  ("i", 4): ("DT_INT32", "int_val"), ("i", 8): ("DT_INT64", "int64_val"),
                  ("b", 1): ("DT_BOOL", "bool_val")}


def _tensor_text(array: np.ndarray) -> str:
    """A tensor with its values spelt out (float32 values as exact decimals)."""
    names = _TENSOR_FIELDS.get((array.dtype.kind, array.dtype.itemsize))
    if names is None:
        raise ValueError(f"cannot write a {array.dtype} tensor")
    dtype, value_field = names
    items = array.ravel().tolist()
    values = "".join(f"{value_field}: {_scalar_text(item)} " for item in items)
    shape = _shape_text(TensorShape(array.shape))
    return f"tensor {{ dtype: {dtype} tensor_shape {{ {shape}}} {values}}}"


def _scalar_text(value: float | int | bool) -> str:
    if isinstance(value, bool):
        return _bool_text(value)
    return repr(value)


def _bool_text(value: bool) -> str:
    return "true" if value else "false"


def _quote(text: str | bytes) -> str:
    """A text-format string literal (ASCII: other bytes and quotes escaped)."""
    data = text.encode() if isinstance(text, str) else text
    chars = []
    for byte in data:
        if byte in b'"\\':
            chars.append("\\" + chr(byte))
        elif 0x20 <= byte < 0x7F:
            chars.append(chr(byte))
        else:
            chars.append(f"\\{byte:03o}")
    return '"' + "".join(chars) + '"'


# ----------------------------------------------------------------------------- for other formats

def message_fields(data: bytes | memoryview) -> Iterator[tuple[int, int, int | memoryview]]:
    """(field number, wire type, value) of one serialised protobuf message, for readers of
    other protobuf formats (the Caffe weights check)."""
    for f in _fields(memoryview(data)):
        yield f.number, f.wire, f.value


def packed_varints(data: memoryview) -> list[int]:
    """The values of a packed repeated integer field."""
    return _varints(_Field(0, _LEN, data))
