"""glTF binary internals (motion/gltf.py): an accessor is read only as the specification allows
(issue 33), checked by an independent reader written here from the specification's text."""

from __future__ import annotations

import copy
import json
import struct
import tracemalloc

import numpy as np
import pytest

from danceanyway.cli import main
from danceanyway.errors import MotionFormatError
from danceanyway.motion import read_motion
from danceanyway.motion.gltf import pack_glb, read_accessor, unpack_glb
from fixtures.characters import moving_dance


@pytest.fixture(scope="module")
def dance():
    return moving_dance(frames=30, fps=30)


def _tampered(path, change) -> None:
    """Rewrite a .glb with ``change(document, binary) -> binary | None`` applied."""
    document, binary = unpack_glb(path.read_bytes(), name=str(path))
    binary = change(document, binary) or binary
    path.write_bytes(pack_glb(document, binary))


def _first_output_view(document: dict) -> dict:
    sampler = document["animations"][0]["samplers"][0]
    return document["bufferViews"][document["accessors"][sampler["output"]]["bufferView"]]


# ------------------------------------------------------------------------- the reported cases

@pytest.mark.parametrize("stride", [-4096, -(2 ** 26), -(2 ** 30), -(2 ** 40)])
def test_a_negative_stride_is_one_line_not_memory_before_the_buffer(tmp_path, dance, stride):
    """Issue 33 (1): stride -4096 read heap memory into the output; -2**26 and beyond crashed."""
    path = dance.save(tmp_path / "d.glb")
    _tampered(path, lambda document, _: _first_output_view(document).update(byteStride=stride))
    with pytest.raises(MotionFormatError, match=rf"d\.glb: accessor \d+ \(node 0's translation\): "
                                                rf"bufferView \d+ byteStride {stride} is not a multiple of 4"):
        read_motion(path)


def test_a_declared_million_frames_over_5_mb_is_refused_before_allocating(tmp_path, dance):
    """Issue 33 (2): every channel on one accessor, byteStride 1, 1M frames: 4.4 GB, then MemoryError."""
    path = dance.save(tmp_path / "d.glb")

    def declare(document, binary):
        animation = document["animations"][0]
        view = len(document["bufferViews"])
        document["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": 5 << 20,
                                        "byteStride": 1})
        document["accessors"].append({"bufferView": view, "componentType": 5126, "count": 10 ** 6, "type": "VEC4"})
        for sampler in animation["samplers"]:
            sampler["input"] = sampler["output"] = len(document["accessors"]) - 1
        document["buffers"][0]["byteLength"] = len(binary) + (5 << 20)
        return binary + bytes(5 << 20)

    _tampered(path, declare)
    assert path.stat().st_size > 5 << 20
    tracemalloc.start()
    try:
        with pytest.raises(MotionFormatError, match=r"d\.glb: accessor \d+ \(key times\): .*byteStride 1 is not"):
            read_motion(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 40 << 20, peak  # the file (twice), nothing of the declared 4 GB
    # With a stride the specification allows, the million elements still do not fit the bytes.
    _tampered(path, lambda document, _: document["bufferViews"][-1].update(byteStride=16))
    with pytest.raises(MotionFormatError, match=r"1000000 elements of 16 bytes every 16 .* do not fit the 5242880 bytes"):
        read_motion(path)


@pytest.mark.parametrize("path_kind, kind, expected", [("translation", "MAT4", "VEC3"), ("rotation", "VEC3", "VEC4"),
                                                       ("translation", "SCALAR", "VEC3")])
def test_an_accessor_of_the_wrong_type_for_its_track_is_one_line(tmp_path, dance, path_kind, kind, expected):
    """Issue 33 (7): a MAT4 accessor for a translation was an internal error."""
    path = dance.save(tmp_path / "d.glb")

    def retype(document, binary):
        animation = document["animations"][0]
        channel = next(c for c in animation["channels"] if c["target"]["path"] == path_kind)
        width = {"MAT4": 16, "VEC3": 3, "SCALAR": 1}[kind]
        view = len(document["bufferViews"])
        document["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": 4 * width * 30})
        document["accessors"].append({"bufferView": view, "componentType": 5126, "count": 30, "type": kind})
        animation["samplers"][channel["sampler"]]["output"] = len(document["accessors"]) - 1
        document["buffers"][0]["byteLength"] = len(binary) + 4 * width * 30
        return binary + np.ones(width * 30, np.float32).tobytes()

    _tampered(path, retype)
    with pytest.raises(MotionFormatError, match=rf"d\.glb: accessor \d+ \(node \d+'s {path_kind}\): "
                                                rf"type {kind}, expected {expected}$"):
        read_motion(path)


def test_a_translation_of_integers_is_refused_and_normalized_rotations_are_read(tmp_path, dance):
    path = dance.save(tmp_path / "d.glb")
    _tampered(path, lambda document, _: document["accessors"][
        document["animations"][0]["samplers"][0]["output"]].update(componentType=5125))
    with pytest.raises(MotionFormatError, match=r"componentType UNSIGNED_INT, expected FLOAT$"):
        read_motion(path)
    # The specification lets a rotation be normalized shorts: read as the same joints (to 1e-4).
    path = dance.save(tmp_path / "s.glb")
    reference = read_motion(path).joints

    def as_shorts(document, binary):
        for sampler, channel in zip(document["animations"][0]["samplers"], document["animations"][0]["channels"]):
            if channel["target"]["path"] != "rotation":
                continue
            accessor = document["accessors"][sampler["output"]]
            quats = read_accessor(document, binary, sampler["output"], name="s.glb")
            raw = np.round(quats * 32767).astype("<i2").tobytes()
            document["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": len(raw)})
            accessor.update(bufferView=len(document["bufferViews"]) - 1, componentType=5122, normalized=True)
            binary += raw + b"\0" * (-len(raw) % 4)
        document["buffers"][0]["byteLength"] = len(binary)
        return binary

    _tampered(path, as_shorts)
    assert np.abs(read_motion(path).joints - reference).max() < 2e-3


def test_a_bad_accessor_on_the_command_line_is_one_line_and_writes_nothing(tmp_path, dance, capsys):
    path = dance.save(tmp_path / "d.glb")
    _tampered(path, lambda document, _: _first_output_view(document).update(byteStride=-4096))
    out = tmp_path / "out"
    assert main(["convert", str(path), "-o", str(out), "--format", "npz", "--quiet"]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "d.glb: accessor" in lines[0] and "byteStride -4096" in lines[0], lines
    assert not out.exists() or not any(out.iterdir())


# ------------------------------------------------------------------------- an independent reader

_SIZE = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_FORMAT = {5120: "b", 5121: "B", 5122: "h", 5123: "H", 5125: "I", 5126: "f"}
_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _natural(value, least: int = 0) -> bool:
    return type(value) is int and value >= least


def _spec_read(document: dict, binary: bytes, index: int) -> np.ndarray | None:
    """The accessor's values by the glTF 2.0 specification (§3.6.2, §5.1, §5.11), one component
    at a time with ``struct`` from the view's own bytes; None where the specification refuses it."""
    acc = document["accessors"][index]
    views = document["bufferViews"]
    if "sparse" in acc or not _natural(acc.get("bufferView")) or acc["bufferView"] >= len(views):
        return None
    view = views[acc["bufferView"]]
    component, kind, count = acc.get("componentType"), acc.get("type"), acc.get("count")
    normalized = acc.get("normalized", False)
    if type(component) is not int or component not in _SIZE or not isinstance(kind, str) or kind not in _COMPONENTS:
        return None
    if type(normalized) is not bool or (normalized and component in (5125, 5126)):
        return None
    size, n = _SIZE[component], _COMPONENTS[kind]
    if kind in ("MAT2", "MAT3") and size < 4:
        return None  # column padding: not read by the package
    declared = document["buffers"][0].get("byteLength", len(binary))
    if type(view.get("buffer")) is not int or view["buffer"] != 0 or not _natural(declared):
        return None
    buffer_bytes = min(declared, len(binary))
    view_offset, view_length = view.get("byteOffset", 0), view.get("byteLength")
    if not _natural(view_offset) or not _natural(view_length, 1) or view_offset + view_length > buffer_bytes:
        return None
    stride = view.get("byteStride", size * n)
    if "byteStride" in view and not (_natural(stride, 4) and stride <= 252 and stride % 4 == 0 and stride >= size * n):
        return None
    offset = acc.get("byteOffset", 0)
    if not _natural(offset) or (view_offset + offset) % size or not _natural(count, 1):
        return None
    if offset + stride * (count - 1) + size * n > view_length:
        return None
    data = binary[view_offset:view_offset + view_length]  # nothing outside the view can be read
    rows = [[struct.unpack_from("<" + _FORMAT[component], data, offset + e * stride + c * size)[0] for c in range(n)]
            for e in range(count)]
    out = np.array(rows, dtype=np.float64 if component == 5126 or normalized else np.int64)
    if normalized:
        out = np.maximum(out / float(2 ** (8 * size - (1 if component in (5120, 5122) else 0)) - 1), -1.0)
    return out


def _base() -> tuple[dict, bytes]:
    """A document of four accessors (tight, interleaved, normalized, offset) over 256 bytes."""
    rng = np.random.default_rng(0)
    binary = rng.normal(size=64).astype("<f4").tobytes()
    document = {
        "buffers": [{"byteLength": 256}],
        "bufferViews": [{"buffer": 0, "byteOffset": 16, "byteLength": 96, "byteStride": 16},
                        {"buffer": 0, "byteOffset": 112, "byteLength": 64},
                        {"buffer": 0, "byteOffset": 176, "byteLength": 80}],
        "accessors": [{"bufferView": 0, "byteOffset": 4, "componentType": 5126, "count": 6, "type": "VEC3"},
                      {"bufferView": 1, "componentType": 5121, "normalized": True, "count": 16, "type": "VEC4"},
                      {"bufferView": 1, "byteOffset": 32, "componentType": 5122, "count": 8, "type": "VEC2"},
                      {"bufferView": 2, "componentType": 5126, "count": 5, "type": "VEC4"}],
    }
    return document, binary


_POOL = [-4096, -(2 ** 40), -1, 0, 1, 2, 3, 4, 5, 6, 8, 12, 16, 20, 28, 32, 64, 80, 96, 252, 253, 256, 257,
         2 ** 31, 2 ** 63, 10 ** 30, 1.0, 4.5, float("nan"), float("inf"), "4", None, True, False, [4], {"a": 1},
         5120, 5121, 5122, 5123, 5124, 5125, 5126, 5127, "SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3",
         "MAT4", "vec3"]
_FIELDS = {"accessor": ["bufferView", "byteOffset", "componentType", "count", "type", "normalized", "sparse"],
           "view": ["buffer", "byteOffset", "byteLength", "byteStride"], "buffer": ["byteLength"]}


def test_every_accessor_the_specification_refuses_is_one_line_and_the_rest_read_exactly():
    """A seeded fuzz of every accessor, bufferView and buffer field (one to three at a time, from
    values around each limit and of every JSON type): the package reads exactly what the
    specification's reader reads, and refuses, in one line naming the file, what it refuses."""
    rng = np.random.default_rng(33)
    read, refused = 0, 0
    for case in range(1500):
        document, binary = _base()
        for _ in range(rng.integers(1, 4)):
            where = ["accessor", "view", "buffer"][rng.integers(3)]
            field = _FIELDS[where][rng.integers(len(_FIELDS[where]))]
            target = (document["accessors"][rng.integers(4)] if where == "accessor" else
                      document["bufferViews"][rng.integers(3)] if where == "view" else document["buffers"][0])
            if rng.random() < 0.1:
                target.pop(field, None)
            else:
                target[field] = copy.deepcopy(_POOL[rng.integers(len(_POOL))])
        index = int(rng.integers(4))
        expected = _spec_read(document, binary, index)
        try:
            got = read_accessor(document, binary, index, name="fuzz.glb")
        except MotionFormatError as err:
            assert expected is None, (case, document, str(err))
            assert str(err).startswith("fuzz.glb: accessor ") and "\n" not in str(err) and len(str(err)) < 300
            refused += 1
            continue
        assert expected is not None, (case, document)
        np.testing.assert_array_equal(got, expected, err_msg=json.dumps(document, default=str))
        read += 1
    assert read > 150 and refused > 700, (read, refused)  # both sides of the line are exercised


def test_interleaved_and_normalized_accessors_read_as_the_specification_says():
    document, binary = _base()
    for index in range(4):
        np.testing.assert_array_equal(read_accessor(document, binary, index, name="x.glb"),
                                      _spec_read(document, binary, index))
    floats = np.frombuffer(binary, "<f4")
    assert np.array_equal(read_accessor(document, binary, 0, name="x.glb")[1], floats[[9, 10, 11]])
    u8 = read_accessor(document, binary, 1, name="x.glb")
    assert u8.min() >= 0 and u8.max() <= 1 and np.allclose(u8[0], np.frombuffer(binary, "u1")[112:116] / 255)


# ------------------------------------------------------------------------- the node hierarchy

def _forest(rng, count: int) -> tuple[list[dict], list[int]]:
    """``count`` nodes in random trees (indices shuffled), each with a random rest transform."""
    labels = rng.permutation(count)
    parent_of = [-1] + [int(rng.integers(-1, i)) if rng.random() < 0.9 else -1 for i in range(1, count)]
    parents = [-1] * count
    nodes: list[dict] = [{} for _ in range(count)]
    for i, p in enumerate(parent_of):
        q = rng.normal(size=4)
        nodes[labels[i]] = {"translation": [float(v) for v in rng.normal(size=3)],
                            "rotation": [float(v) for v in q / np.linalg.norm(q)],
                            "scale": [float(v) for v in rng.uniform(0.5, 2, 3)]}
        if p >= 0:
            parents[labels[i]] = int(labels[p])
    for child, p in enumerate(parents):
        if p >= 0:
            nodes[p].setdefault("children", []).append(child)
    return nodes, parents


def _walked(nodes: list[dict], parents: list[int], i: int) -> np.ndarray:
    """A node's world transform by walking up to its root (quadratic, and plain)."""
    from fixtures.characters import quat_matrix

    m = np.eye(4)
    while i >= 0:
        local = np.eye(4)
        local[:3, :3] = quat_matrix(nodes[i]["rotation"]) * np.asarray(nodes[i]["scale"])
        local[:3, 3] = nodes[i]["translation"]
        m, i = local @ m, parents[i]
    return m


def test_random_forests_walk_once_to_the_same_transforms():
    from danceanyway.motion.gltf import node_hierarchy, node_world_matrices

    rng = np.random.default_rng(2)
    for _ in range(40):
        nodes, parents = _forest(rng, int(rng.integers(1, 60)))
        got_parents, order = node_hierarchy({"nodes": nodes}, name="f.glb")
        assert got_parents == parents and sorted(order) == list(range(len(nodes)))
        position = {k: n for n, k in enumerate(order)}
        assert all(position[p] < position[c] for c, p in enumerate(parents) if p >= 0)
        world = node_world_matrices({"nodes": nodes}, name="f.glb")
        for i in rng.choice(len(nodes), size=min(5, len(nodes)), replace=False):
            assert np.allclose(world[i], _walked(nodes, parents, int(i)), atol=1e-9)


_BAD_CHILDREN = [5, "1", None, {"0": 1}, 1.5, True, [True], [1.0], ["1"], [-1], [10 ** 9], [[1]], [None]]


def test_every_malformed_hierarchy_is_one_line_naming_the_node():
    """A seeded generator of broken forests: ``children`` of every wrong JSON type or holding a
    non-index, a node with two parents, a node its own child, and cycles of every length."""
    from danceanyway.motion.gltf import node_hierarchy

    rng = np.random.default_rng(3)
    for case in range(300):
        nodes, parents = _forest(rng, int(rng.integers(2, 40)))
        broken = int(rng.integers(len(nodes)))
        kind = case % 4
        if kind == 0:
            nodes[broken]["children"] = copy.deepcopy(_BAD_CHILDREN[rng.integers(len(_BAD_CHILDREN))])
            expected = rf"node {broken}'s children"
        elif kind == 1:  # a second parent
            other = next((i for i in range(len(nodes)) if parents[i] >= 0 and parents[i] != broken and i != broken), None)
            if other is None:
                continue
            nodes[broken].setdefault("children", []).append(other)
            expected = rf"node {other} is a child of nodes \d+ and \d+"
        elif kind == 2:
            nodes[broken].setdefault("children", []).append(broken)
            expected = rf"node {broken} is a child of itself"
        else:  # a root made the child of one of its own descendants: a cycle
            root = broken
            while parents[root] >= 0:
                root = parents[root]
            below = [i for i in range(len(nodes)) if i != root and _root_of(parents, i) == root]
            if not below:
                continue
            nodes[below[rng.integers(len(below))]].setdefault("children", []).append(root)
            expected = r"has a cycle \(through node \d+\)"
        with pytest.raises(MotionFormatError, match=rf"^f\.glb: .*{expected}") as err:
            node_hierarchy({"nodes": nodes}, name="f.glb")
        assert "\n" not in str(err.value) and len(str(err.value)) < 200


def _root_of(parents: list[int], i: int) -> int:
    while parents[i] >= 0:
        i = parents[i]
    return i


def _nan_track(document, binary):
    accessor = document["accessors"][document["animations"][0]["samplers"][1]["output"]]
    view = document["bufferViews"][accessor["bufferView"]]
    data = bytearray(binary)
    data[view["byteOffset"]:view["byteOffset"] + 4] = np.float32(np.nan).tobytes()
    return bytes(data)


@pytest.mark.parametrize("case, change, expected", [
    ("a NaN rest translation", lambda d, _: d["nodes"][3].update(translation=[0, float("nan"), 0]),
     r"node 3 'spine1': translation \[0, nan, 0\] is not 3 finite numbers"),
    ("a rotation of 1e300", lambda d, _: d["nodes"][5].update(rotation=[1e300, 0, 0, 1]),
     r"node 5 'right_knee': rotation \[1e\+300, 0, 0, 1\] is not a unit quaternion"),
    ("a NaN in a track", _nan_track, r"accessor \d+ \(node 0's rotation\) holds NaN or infinite values"),
    ("an unhashable node name", lambda d, _: d["nodes"][4].update(name=["left_knee"]), r"not a danceanyway dance.*left_knee"),
])
def test_a_dance_glb_with_bad_nodes_or_tracks_is_one_line(tmp_path, dance, recwarn, case, change, expected):
    path = dance.save(tmp_path / "d.glb")
    _tampered(path, change)
    with pytest.raises(MotionFormatError, match=rf"^{path}: {expected}"):
        read_motion(path)
    assert [str(w.message) for w in recwarn] == []


def test_a_nodes_matrix_becomes_the_translation_rotation_and_scale_it_is():
    """An animated node must be TRS (glTF 3.5.3): ``matrix_to_trs`` gives back T * R * S equal
    to the matrix for seeded rotations, translations and scales, mirrored ones (one or three
    negative scales) and a zero scale included, with a unit quaternion."""
    from danceanyway.motion.gltf import matrix_to_trs, node_local_matrix
    from danceanyway.skeleton import quat_to_matrix

    rng = np.random.default_rng(33)
    for case in range(60):
        q = rng.normal(size=4)
        scale = rng.uniform(0.01, 100, size=3) * (rng.choice([-1, 1], size=3) if case % 3 else 1)
        if case % 10 == 9:
            scale[rng.integers(3)] = 0.0
        local = np.eye(4)
        local[:3, :3] = quat_to_matrix(q) * scale
        local[:3, 3] = rng.normal(size=3) * 10
        trs = matrix_to_trs([float(v) for v in local.T.ravel()])
        assert abs(np.linalg.norm(trs["rotation"]) - 1) < 1e-12
        np.testing.assert_allclose(node_local_matrix(trs, name="case"), local, atol=1e-9 * np.abs(local).max(),
                                   err_msg=str(case))
