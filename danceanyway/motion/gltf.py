"""glTF 2.0 binary files (GLB): the container, a buffer builder, and a reader of characters.

What this module holds, and why it is hand-written (docs/design/libraries.md):

- :func:`pack_glb` / :func:`unpack_glb`: the GLB container is a 12-byte header and two chunks
  (JSON, BIN), so it is a few lines here; a user's character is kept as its own JSON dict, which
  keeps every extension and extra it has (VRM's included) exactly as they were, and appends to it.
- :class:`BufferBuilder`: typed accessors appended to one binary buffer, with the ``min``/``max``
  and alignment rules of the specification (§3.6.2), so every writer states them the same way.
- :func:`node_matrices`: the rest transforms (local and world) of every node of a glTF.

Layout conventions of every file this package writes: y up, metres, +z forward (glTF's own),
quaternions ``(x, y, z, w)``, matrices column-major in the JSON.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MotionFormatError, shown
from ..io import parse_json
from ..skeleton import matrix_to_quat, quat_to_matrix
from .core import check_regular_file

GLB_MAGIC = 0x46546C67  # "glTF"
CHUNK_JSON = 0x4E4F534A  # "JSON"
CHUNK_BIN = 0x004E4942  # "BIN\0"
# Component types (§3.6.2.2) and element sizes by type.
BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
_COMPONENT = {np.dtype(np.float32): FLOAT, np.dtype(np.uint8): UNSIGNED_BYTE,
              np.dtype(np.uint16): UNSIGNED_SHORT, np.dtype(np.uint32): UNSIGNED_INT}
# What is read: glTF is little-endian.
_DTYPE = {BYTE: np.dtype("<i1"), UNSIGNED_BYTE: np.dtype("<u1"), SHORT: np.dtype("<i2"),
          UNSIGNED_SHORT: np.dtype("<u2"), UNSIGNED_INT: np.dtype("<u4"), FLOAT: np.dtype("<f4")}
_COMPONENT_NAME = {BYTE: "BYTE", UNSIGNED_BYTE: "UNSIGNED_BYTE", SHORT: "SHORT", UNSIGNED_SHORT: "UNSIGNED_SHORT",
                   UNSIGNED_INT: "UNSIGNED_INT", FLOAT: "FLOAT"}
#: (componentType, normalized) pairs an animation sampler may use (§5.25): key times and
#: translations are floats; rotations floats or normalized integers.
FLOATS: tuple[tuple[int, bool], ...] = ((FLOAT, False),)
UNIT_COMPONENTS: tuple[tuple[int, bool], ...] = ((FLOAT, False), (BYTE, True), (UNSIGNED_BYTE, True),
                                                 (SHORT, True), (UNSIGNED_SHORT, True))
_TYPE_BY_WIDTH = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def pack_glb(document: dict[str, Any], binary: bytes) -> bytes:
    """One GLB file: the JSON chunk (space-padded) and the BIN chunk (zero-padded) of ``document``."""
    text = json.dumps(document, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    binary = bytes(binary) + b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<II", len(text), CHUNK_JSON) + text
    if binary:
        chunks += struct.pack("<II", len(binary), CHUNK_BIN) + binary
    return struct.pack("<III", GLB_MAGIC, 2, 12 + len(chunks)) + chunks


def unpack_glb(data: bytes, *, name: str) -> tuple[dict[str, Any], bytes]:
    """The JSON document and BIN chunk of a GLB; MotionFormatError naming ``name`` otherwise."""
    def bad(problem: str) -> MotionFormatError:
        return MotionFormatError(f"{name}: not a valid glTF binary (.glb): {problem}")

    if len(data) < 20:
        raise bad(f"{len(data)} bytes, shorter than a GLB header")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC:
        raise bad("it does not start with 'glTF'")
    if version != 2:
        raise bad(f"container version {version}, expected 2")
    if length != len(data):
        raise bad(f"the header says {length} bytes, the file has {len(data)}")
    document: dict[str, Any] | None = None
    binary = b""
    at = 12
    while at < length:
        if at + 8 > length:
            raise bad(f"a chunk header runs past the end at byte {at}")
        size, kind = struct.unpack_from("<II", data, at)
        if at + 8 + size > length:
            raise bad(f"a chunk of {size} bytes runs past the end at byte {at}")
        body = data[at + 8:at + 8 + size]
        if kind == CHUNK_JSON and document is None:
            try:
                text = body.decode("utf-8")
            except UnicodeDecodeError:
                raise bad("its JSON chunk is not UTF-8") from None
            document = parse_json(text, where=f"{name}: the JSON chunk", error=MotionFormatError)
        elif kind == CHUNK_BIN and not binary:
            binary = body
        at += 8 + size
    if not isinstance(document, dict):
        raise bad("no JSON chunk with an object")
    return document, binary


class BufferBuilder:
    """Accessors appended to one buffer (views 4-byte aligned), for one glTF document."""

    def __init__(self, document: dict[str, Any], *, buffer: int = 0, binary: bytes = b"") -> None:
        self.document = document
        self.buffer = buffer
        self.parts: list[bytes] = [binary] if binary else []
        self.length = len(binary)
        for key in ("accessors", "bufferViews"):
            document.setdefault(key, [])

    def add(self, array: np.ndarray, *, target: int | None = None, bounds: bool = False,
            normalized: bool = False) -> int:
        """Append ``array`` (rows x width) as one accessor; its index. ``bounds`` writes min/max."""
        array = np.ascontiguousarray(array)
        if array.dtype not in _COMPONENT:
            raise TypeError(f"BufferBuilder.add: unsupported dtype {array.dtype}")
        rows = array.shape[0]
        width = int(np.prod(array.shape[1:])) if array.ndim > 1 else 1
        pad = -self.length % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.length += pad
        raw = array.tobytes()
        view: dict[str, Any] = {"buffer": self.buffer, "byteOffset": self.length, "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.document["bufferViews"].append(view)
        self.parts.append(raw)
        self.length += len(raw)
        accessor: dict[str, Any] = {"bufferView": len(self.document["bufferViews"]) - 1,
                                    "componentType": _COMPONENT[array.dtype], "count": rows,
                                    "type": _TYPE_BY_WIDTH[width]}
        if normalized:
            accessor["normalized"] = True
        if bounds:
            flat = array.reshape(rows, width)
            cast = float if array.dtype == np.float32 else int
            accessor["min"] = [cast(v) for v in flat.min(axis=0)]
            accessor["max"] = [cast(v) for v in flat.max(axis=0)]
        self.document["accessors"].append(accessor)
        return len(self.document["accessors"]) - 1

    def binary(self) -> bytes:
        """The buffer's bytes so far; also sets the buffer's ``byteLength``."""
        data = b"".join(self.parts)
        buffers = self.document.setdefault("buffers", [])
        while len(buffers) <= self.buffer:
            buffers.append({"byteLength": 0})
        buffers[self.buffer]["byteLength"] = len(data)
        return data


def _is_int(value: Any, lo: int = 0, hi: int | None = None) -> bool:
    """Whether a JSON value is an integer (not a bool) in ``lo .. hi`` (inclusive)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= lo and (hi is None or value <= hi)


@dataclass(frozen=True)
class _Layout:
    """Where an accessor's elements lie in the binary chunk, every field checked."""

    start: int  # byte of the first element
    stride: int  # bytes from one element to the next
    count: int
    component: int
    width: int  # components per element
    normalized: bool


def _accessor_layout(document: dict[str, Any], binary: bytes, index: Any, where: str) -> _Layout:
    """The checked layout of an accessor (glTF 2.0 §3.6.2, §5.1, §5.11): every number an int in
    its range, the stride 4..252 and a multiple of 4, the elements inside the view and the view
    inside the buffer. MotionFormatError naming ``where`` and the field otherwise."""
    def bad(problem: str) -> MotionFormatError:
        return MotionFormatError(f"{where}: {problem}")

    accessors, views = document.get("accessors"), document.get("bufferViews")
    if not isinstance(accessors, list) or not _is_int(index, 0, len(accessors) - 1) or not isinstance(
            accessors[index], dict):
        raise bad("no such accessor")
    acc = accessors[index]
    if "sparse" in acc:
        raise bad("a sparse accessor (not read; export without sparse accessors)")
    if not isinstance(views, list) or not _is_int(acc.get("bufferView"), 0, len(views) - 1) or not isinstance(
            views[acc["bufferView"]], dict):
        raise bad(f"bufferView {shown(acc.get('bufferView'))} does not exist")
    view_at = f"bufferView {acc['bufferView']}"
    view = views[acc["bufferView"]]
    component, kind, count = acc.get("componentType"), acc.get("type"), acc.get("count")
    if not isinstance(component, int) or component not in _DTYPE:
        raise bad(f"componentType {shown(component)} is not one of glTF's ({', '.join(map(str, sorted(_DTYPE)))})")
    if not isinstance(kind, str) or kind not in _WIDTH:
        raise bad(f"type {shown(kind)} is not one of glTF's ({', '.join(_WIDTH)})")
    normalized = acc.get("normalized", False)
    if not isinstance(normalized, bool) or (normalized and component in (FLOAT, UNSIGNED_INT)):
        raise bad(f"normalized {shown(normalized)} is not allowed for componentType {component}")
    itemsize, width = _DTYPE[component].itemsize, _WIDTH[kind]
    if kind in ("MAT2", "MAT3") and itemsize < 4:
        raise bad(f"a {kind} of {itemsize}-byte components (padded columns; not read)")
    element = itemsize * width
    buffer_bytes = _buffer_length(document, view, binary, bad, view_at)
    view_offset, view_length = view.get("byteOffset", 0), view.get("byteLength")
    if not _is_int(view_offset) or not _is_int(view_length, 1) or view_offset + view_length > buffer_bytes:
        raise bad(f"{view_at} (byteOffset {shown(view_offset)}, byteLength {shown(view_length)}) "
                  f"does not lie within the {buffer_bytes} bytes of its buffer")
    stride = view.get("byteStride", element)
    if "byteStride" in view and not (_is_int(stride, 4, 252) and stride % 4 == 0 and stride >= element):
        raise bad(f"{view_at} byteStride {shown(stride)} is not a multiple of 4 from 4 to 252 "
                  f"of at least the element's {element} bytes")
    offset = acc.get("byteOffset", 0)
    if not _is_int(offset) or (view_offset + offset) % itemsize:
        raise bad(f"byteOffset {shown(offset)} is not a non-negative multiple of the component size {itemsize}")
    if not _is_int(count, 1):
        raise bad(f"count {shown(count)} is not a positive integer")
    if offset + stride * (count - 1) + element > view_length:
        raise bad(f"{count} elements of {element} bytes every {stride} from byte {offset} "
                  f"do not fit the {view_length} bytes of {view_at}")
    return _Layout(start=view_offset + offset, stride=stride, count=count, component=component, width=width,
                   normalized=normalized)


def _buffer_length(document: dict[str, Any], view: dict[str, Any], binary: bytes, bad, view_at: str) -> int:
    """The bytes of buffer 0, the GLB's binary chunk (the only buffer read): the chunk's length, or
    the buffer's declared ``byteLength`` if that is shorter."""
    if view.get("buffer") != 0 or isinstance(view.get("buffer"), bool):
        raise bad(f"{view_at} is in buffer {shown(view.get('buffer'))}, not the file's own binary chunk (buffer 0)")
    buffers = document.get("buffers")
    buffer = buffers[0] if isinstance(buffers, list) and buffers and isinstance(buffers[0], dict) else {}
    declared = buffer.get("byteLength", len(binary))
    if not _is_int(declared):
        raise bad(f"buffer 0's byteLength {shown(declared)} is not a non-negative integer")
    return min(declared, len(binary))


def read_accessor(document: dict[str, Any], binary: bytes, index: int, *, name: str, what: str = "",
                  types: tuple[str, ...] | None = None,
                  components: tuple[tuple[int, bool], ...] | None = None) -> np.ndarray:
    """Accessor ``index`` of a GLB (its binary chunk, buffer 0) as a (count, width) array.

    Every field is checked before anything is allocated (:func:`_accessor_layout`), so no
    accessor reads outside its bufferView or the buffer, and an array costs what the file holds.
    ``types`` and ``components`` (``(componentType, normalized)`` pairs) are what the caller's
    use allows (e.g. ``("VEC4",)`` for a rotation); ``what`` names that use in messages. Floats
    come back as float64, normalized integers as float64 in [-1, 1], other integers as they are.
    """
    where = f"{name}: accessor {shown(index)}" + (f" ({what})" if what else "")
    layout = _accessor_layout(document, binary, index, where)
    kind = document["accessors"][index]["type"]
    if types is not None and kind not in types:
        raise MotionFormatError(f"{where}: type {kind}, expected {' or '.join(types)}")
    if components is not None and (layout.component, layout.normalized) not in components:
        allowed = ", ".join(f"{_COMPONENT_NAME[c]}{' normalized' if n else ''}" for c, n in components)
        raise MotionFormatError(f"{where}: componentType {_COMPONENT_NAME[layout.component]}"
                                f"{' normalized' if layout.normalized else ''}, expected {allowed}")
    dtype = _DTYPE[layout.component]
    element = dtype.itemsize * layout.width
    span = layout.stride * (layout.count - 1) + element
    raw = np.frombuffer(binary, dtype=np.uint8, count=span, offset=layout.start)
    if layout.stride != element:  # interleaved: copy into whole strides, then keep each element
        padded = np.zeros(layout.stride * layout.count, dtype=np.uint8)
        padded[:span] = raw
        raw = np.ascontiguousarray(padded.reshape(layout.count, layout.stride)[:, :element])
    out = raw.copy().view(dtype).reshape(layout.count, layout.width)
    if layout.normalized:  # §3.11: signed values clamp at -1
        return np.maximum(out.astype(np.float64) / float(np.iinfo(dtype).max), -1.0)
    return out.astype(np.float64) if dtype == np.float32 else out


#: The largest magnitude of a number in a node's transform, and of a rest world transform:
#: far beyond any character (metres, or centimetres under a 0.01 armature), and small enough
#: that no product or norm of them overflows.
MAX_TRANSFORM_VALUE = 1e7
MAX_WORLD_VALUE = 1e12
# A node's (field, size, what it must be): §5.25.
_TRS = (("translation", 3, "3 finite numbers (x, y, z)"), ("scale", 3, "3 finite numbers (x, y, z)"),
        ("rotation", 4, "a unit quaternion of 4 finite numbers (x, y, z, w)"), ("matrix", 16, "16 finite numbers"))
_DEFAULTS = {"translation": [0.0, 0.0, 0.0], "scale": [1.0, 1.0, 1.0], "rotation": [0.0, 0.0, 0.0, 1.0]}


def node_label(index: int, node: Any) -> str:
    """How messages name a node: its index, and its name if it has one."""
    name = node.get("name") if isinstance(node, dict) else None
    return f"node {index}" + (f" {shown(name)}" if isinstance(name, str) else "")


def _finite_numbers(value: Any, size: int) -> list[float] | None:
    """``value`` as ``size`` floats, each finite and within :data:`MAX_TRANSFORM_VALUE`; None if not."""
    if not isinstance(value, list) or len(value) != size:
        return None
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None
        try:
            number = float(v)
        except OverflowError:  # an integer of hundreds of digits
            return None
        if not abs(number) <= MAX_TRANSFORM_VALUE:  # NaN, inf or absurd
            return None
        out.append(number)
    return out


def _node_fields(node: dict[str, Any], index: int, name: str) -> dict[str, list[float]]:
    """A node's checked transform fields (defaults filled in); MotionFormatError naming the
    file, the node and the field. A rotation must be a unit quaternion (to 1 %), normalised here."""
    fields = {}
    for field, size, expected in _TRS:
        if field not in node:
            continue
        numbers = _finite_numbers(node[field], size)
        if numbers is not None and field == "rotation":
            length = math.hypot(*numbers)  # no overflow, no numpy warning
            numbers = [v / length for v in numbers] if abs(length - 1.0) <= 0.01 else None
        if numbers is None:
            raise MotionFormatError(f"{name}: {node_label(index, node)}: {field} {shown(node[field])} is not {expected}")
        fields[field] = numbers
    return fields


def node_local_matrix(node: dict[str, Any], *, name: str, index: int = 0) -> np.ndarray:
    """A node's local 4x4 transform (row-major numpy) from ``matrix`` or T * R * S, checked."""
    return node_local_matrices([node], name=name, first=index)[0]


def node_local_matrices(nodes: list[dict[str, Any]], *, name: str, first: int = 0) -> np.ndarray:
    """The local 4x4 transforms (row-major) of nodes, (N, 4, 4), from ``matrix`` or T * R * S,
    computed together. Every field is checked first (:func:`_node_fields`), so no numpy
    warning can follow; ``first`` is the index of ``nodes[0]`` in messages."""
    count = len(nodes)
    rotations = np.tile([1.0, 0.0, 0.0, 0.0], (count, 1))  # (w, x, y, z)
    scales, translations = np.ones((count, 3)), np.zeros((count, 3))
    matrices: dict[int, list[float]] = {}
    for i, node in enumerate(nodes):
        fields = _node_fields(node, first + i, name)
        if "matrix" in fields:
            matrices[i] = fields["matrix"]
            continue
        x, y, z, w = fields.get("rotation", _DEFAULTS["rotation"])
        rotations[i] = (w, x, y, z)
        scales[i] = fields.get("scale", _DEFAULTS["scale"])
        translations[i] = fields.get("translation", _DEFAULTS["translation"])
    local = np.tile(np.eye(4), (count, 1, 1))
    local[:, :3, :3] = quat_to_matrix(rotations) * scales[:, None, :]
    local[:, :3, 3] = translations
    for i, matrix in matrices.items():
        local[i] = np.asarray(matrix, dtype=np.float64).reshape(4, 4).T
    return local


def matrix_to_trs(matrix: list[float]) -> dict[str, list[float]]:
    """A node's ``matrix`` (16 numbers, column-major, checked) as ``translation``, ``rotation``
    (a unit quaternion ``x, y, z, w``) and ``scale``, whose T * R * S is the matrix again.

    An animated node must be given by TRS (glTF 2.0, §3.5.3: a node targeted by an animation has
    no ``matrix``), and the specification requires a node's matrix to be decomposable to TRS.
    The scales are the columns' lengths, the first negated where the matrix mirrors; the rotation
    is the nearest one to the columns (a skew, which the specification forbids, is dropped).
    """
    local = np.asarray(matrix, dtype=np.float64).reshape(4, 4).T
    basis = local[:3, :3]
    scale = np.linalg.norm(basis, axis=0)
    if np.linalg.det(basis) < 0:
        scale[0] = -scale[0]
    u, _, vt = np.linalg.svd(basis * np.where(scale < 0, -1.0, 1.0))
    if np.linalg.det(u @ vt) < 0:  # a zero scale leaves the sign of one axis free
        u[:, -1] = -u[:, -1]
    w, x, y, z = matrix_to_quat(u @ vt)
    return {"translation": local[:3, 3].tolist(), "rotation": [float(x), float(y), float(z), float(w)],
            "scale": scale.tolist()}


def node_hierarchy(document: dict[str, Any], *, name: str) -> tuple[list[int], list[int]]:
    """The parent of every node (-1 for a root) and an order with every parent before its
    children, in one pass over the nodes (linear: a 100k-node chain is walked once).

    MotionFormatError naming ``name`` where a ``children`` is not a list of node indices, a node
    has two parents or is its own child, or the nodes form a cycle (§5.25: the nodes are a forest).
    """
    nodes = document.get("nodes", [])
    if not isinstance(nodes, list) or not all(isinstance(node, dict) for node in nodes):
        raise MotionFormatError(f"{name}: its nodes are not a list of objects")
    count = len(nodes)
    parents = [-1] * count
    for i, node in enumerate(nodes):
        children = node.get("children", [])
        if not isinstance(children, list):
            raise MotionFormatError(f"{name}: node {i}'s children {shown(children)} is not a list of node indices")
        for child in children:
            if not _is_int(child, 0, count - 1):
                raise MotionFormatError(f"{name}: node {i}'s children hold {shown(child)}, "
                                        f"not a node index (0 to {count - 1})")
            if parents[child] >= 0 or child == i:
                raise MotionFormatError(f"{name}: the node hierarchy is malformed: node {child} is a child of "
                                        f"{'itself' if child == i else f'nodes {parents[child]} and {i}'}")
            parents[child] = i
    order = [i for i in range(count) if parents[i] < 0]
    for i in order:  # grows as it goes: breadth first from the roots
        order.extend(nodes[i].get("children", []))
    if len(order) < count:
        reached = set(order)
        raise MotionFormatError(f"{name}: the node hierarchy has a cycle (through node "
                                f"{next(i for i in range(count) if i not in reached)})")
    return parents, order


def node_parents(document: dict[str, Any], *, name: str) -> list[int]:
    """The parent of every node (-1 for a root), checked (:func:`node_hierarchy`)."""
    return node_hierarchy(document, name=name)[0]


def node_world_matrices(document: dict[str, Any], *, name: str) -> np.ndarray:
    """World 4x4 transforms (row-major) of every node at rest, (N, 4, 4): one walk down the
    hierarchy, each node's parent done before it."""
    nodes = document.get("nodes") or []
    parents, order = node_hierarchy(document, name=name)
    world = node_local_matrices(nodes, name=name)
    with np.errstate(all="ignore"):  # a product past float range is refused below, not warned about
        for i in order:
            if parents[i] >= 0:
                world[i] = world[parents[i]] @ world[i]
    bad = ~(np.abs(world) <= MAX_WORLD_VALUE).all(axis=(1, 2))
    if bad.any():
        first = next(i for i in order if bad[i])
        raise MotionFormatError(f"{name}: {node_label(first, nodes[first])}: its rest transform is out of range "
                                f"(the scales and translations above it multiply past {MAX_WORLD_VALUE:g})")
    return world


def read_glb(path: Path, *, max_bytes: int) -> tuple[dict[str, Any], bytes]:
    """A GLB file's document and binary chunk, refused over ``max_bytes`` (one line naming it)."""
    size = check_regular_file(path, limit=max_bytes, what="glTF binary (.glb)")
    with open(path, "rb") as fh:
        data = fh.read(size + 1)
    return unpack_glb(data, name=str(path))


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """Quaternions (T, ..., 4) with each frame's sign chosen nearest the frame before, so linear
    interpolation between keys (glTF's LINEAR, a normalised lerp) never goes the long way round."""
    q = np.array(q, dtype=np.float64)
    if q.shape[0] < 2:
        return q
    # Frame t flips if the product of the signs of every dot product up to t is negative.
    signs = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0)
    flips = np.concatenate([np.ones((1,) + signs.shape[1:]), np.cumprod(signs, axis=0)])
    return q * flips[..., None]


def add_animation(document: dict[str, Any], builder: BufferBuilder, *, name: str, times: np.ndarray,
                  channels: list[tuple[int, str, np.ndarray]]) -> int:
    """One animation of LINEAR channels ``(node, "rotation"|"translation", (T, 4|3) values)``
    keyed at ``times`` (seconds); rotations are ``(x, y, z, w)``. Its index."""
    time_accessor = builder.add(np.asarray(times, dtype=np.float32), bounds=True)
    samplers, targets = [], []
    for node, path, values in channels:
        samplers.append({"input": time_accessor, "interpolation": "LINEAR",
                         "output": builder.add(np.asarray(values, dtype=np.float32))})
        targets.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})
    document.setdefault("animations", []).append({"name": name, "samplers": samplers, "channels": targets})
    return len(document["animations"]) - 1


def gltf_quaternions(rotations_wxyz: np.ndarray) -> np.ndarray:
    """(w, x, y, z) quaternions as glTF's (x, y, z, w), sign-continuous over the first axis."""
    q = continuous_quaternions(rotations_wxyz)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)
