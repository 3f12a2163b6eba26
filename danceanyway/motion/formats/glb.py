"""The glTF binary format (.glb): the dance on the package's skinned mannequin, one file.

What a ``.glb`` holds (glTF 2.0, y up, metres, +z forward):

- the SMPL-24 skeleton as joint nodes named as in the BVH (``pelvis``, ``left_hip``, ...),
  each at its rest offset from its parent, the pelvis at its standing height;
- a skinned mesh, :func:`~danceanyway.motion.mannequin.mannequin` (one material), bound to
  those joints in the rest pose;
- one animation, ``dance``, keyed at every output frame (``1 / fps`` apart): the pelvis'
  translation and every joint's local rotation, linear, so the joints play exactly the npz's;
- the dance's metadata under ``asset.extras.danceanyway`` (genre, seed, music, ...).

The reader takes back the files this package writes (the joint names above) and plays their
animation through the node hierarchy, so ``view``, ``convert`` and ``metrics`` read them too.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from ...version import __version__
from ...errors import MotionFormatError
from ...skeleton import (
    JOINT_NAMES, NUM_JOINTS, PARENTS, REST_OFFSETS, axis_angle_to_quat, bones_to_joints, bones_to_rotations,
    joints_to_bones, quat_to_matrix, rest_positions, rigidify,
)
from ..core import Exportable, Motion
from ..gltf import (
    ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOATS, UNIT_COMPONENTS, BufferBuilder, add_animation, gltf_quaternions,
    node_local_matrix, pack_glb, read_accessor, read_glb,
)
from ..mannequin import Mesh, mannequin
from . import MotionFormat

#: The largest .glb read back as a dance (a 2-hour dance at 60 fps is about 170 MB).
MAX_GLB_BYTES = 256 << 20
ANIMATION_NAME = "dance"
MESH_NAME = "mannequin"
# What a joint's track may be (glTF 2.0 §5.25): the only channels the reader plays.
_TRACKS = {"translation": dict(types=("VEC3",), components=FLOATS),
           "rotation": dict(types=("VEC4",), components=UNIT_COMPONENTS)}
# A light warm grey, matte: reads well on the viewers' light and dark backgrounds alike.
BODY_COLOUR = (0.78, 0.74, 0.70, 1.0)


def skeleton_nodes(offsets: np.ndarray, names: tuple[str, ...] = JOINT_NAMES) -> list[dict[str, Any]]:
    """The joint nodes, SMPL order: each at its rest offset, children listed (node j = joint j)."""
    nodes = [{"name": names[j], "translation": [float(v) for v in offsets[j]]} for j in range(NUM_JOINTS)]
    for j in range(1, NUM_JOINTS):
        nodes[PARENTS[j]].setdefault("children", []).append(j)
    return nodes


def standing_height() -> float:
    """The pelvis' height at rest with the mannequin's soles on the floor (y = 0)."""
    return float(-mannequin().positions[:, 1].min())


def dance_document(dance: Exportable) -> dict[str, Any]:
    """A new glTF document for a dance: its asset (generator, the dance's metadata) and scene 0."""
    return {"asset": {"version": "2.0", "generator": f"danceanyway {__version__}",
                      "extras": {"danceanyway": json.loads(json.dumps(dance.metadata, default=str))}},
            "scene": 0}


def add_skeleton_animation(document: dict[str, Any], builder: BufferBuilder, *, fps: float,
                           pelvis: np.ndarray, rotations: np.ndarray) -> int:
    """The dance animation of the 24 joint nodes 0-23: the pelvis' translation (T, 3) and every
    joint's local rotation (T, 24, 4), ``(w, x, y, z)``, keyed at every frame."""
    quats = np.moveaxis(gltf_quaternions(rotations), 1, 0)
    return add_animation(document, builder, name=ANIMATION_NAME, times=np.arange(len(pelvis)) / fps,
                         channels=[(0, "translation", pelvis)] + [(j, "rotation", q) for j, q in enumerate(quats)])


def add_skinned_mesh(document: dict[str, Any], builder: BufferBuilder, mesh: Mesh, *, joints: list[int],
                     inverse_bind: np.ndarray, name: str, colour: tuple[float, ...] = BODY_COLOUR,
                     offset: np.ndarray | None = None) -> None:
    """Mesh 0, material 0 and skin 0: ``mesh`` moved by ``offset``, bound to the nodes ``joints``
    (skin slot k = SMPL joint k) with the row-major (24, 4, 4) ``inverse_bind`` matrices."""
    attributes = {
        "POSITION": builder.add((mesh.positions + (0.0 if offset is None else offset)).astype(np.float32),
                                target=ARRAY_BUFFER, bounds=True),
        "NORMAL": builder.add(mesh.normals, target=ARRAY_BUFFER),
        "JOINTS_0": builder.add(mesh.joints, target=ARRAY_BUFFER),
        "WEIGHTS_0": builder.add(mesh.weights, target=ARRAY_BUFFER),
    }
    indices = builder.add(mesh.indices, target=ELEMENT_ARRAY_BUFFER)
    document["meshes"] = [{"name": name, "primitives": [
        {"attributes": attributes, "indices": indices, "material": 0, "mode": 4}]}]
    document["materials"] = [{"name": name, "pbrMetallicRoughness": {
        "baseColorFactor": list(colour), "metallicFactor": 0.0, "roughnessFactor": 0.6}}]
    document["skins"] = [{"name": "smpl24", "joints": list(joints), "skeleton": joints[0],
                          "inverseBindMatrices": builder.add(
                              np.transpose(inverse_bind, (0, 2, 1)).reshape(len(joints), 16).astype(np.float32))}]


def glb_bytes(dance: Exportable) -> bytes:
    """The ``.glb`` file of a dance: skeleton, mannequin, animation (the module docstring)."""
    document = dance_document(dance)
    builder = BufferBuilder(document)
    lift = np.array([0.0, standing_height(), 0.0])
    nodes = skeleton_nodes(REST_OFFSETS)
    nodes[0]["translation"] = [float(v) for v in lift]
    nodes.append({"name": MESH_NAME, "mesh": 0, "skin": 0})
    document["nodes"] = nodes
    document["scenes"] = [{"name": "danceanyway", "nodes": [0, NUM_JOINTS]}]
    # Inverse bind matrices of the lifted rest pose (no rest rotations: translations only).
    inverse_bind = np.tile(np.eye(4), (NUM_JOINTS, 1, 1))
    inverse_bind[:, :3, 3] = -(rest_positions() + lift)
    add_skinned_mesh(document, builder, mannequin(), joints=list(range(NUM_JOINTS)), inverse_bind=inverse_bind,
                     name=MESH_NAME, offset=lift)
    add_skeleton_animation(document, builder, fps=dance.fps, pelvis=dance.joints[:, 0],
                           rotations=axis_angle_to_quat(dance.rotations))
    return pack_glb(document, builder.binary())


def figure_glb(motion: Motion) -> bytes:
    """The ``.glb`` the viewer's mannequin plays for any motion: the file itself if it is one,
    else the motion made rigid on the SMPL rest skeleton, as ``convert`` would export it."""
    if motion.path is not None and Path(motion.path).suffix.lower() == ".glb":
        return Path(motion.path).read_bytes()
    bones, root = joints_to_bones(motion.joints)
    bones = rigidify(bones)
    rigid = SimpleNamespace(joints=bones_to_joints(bones, root), fps=motion.fps,
                            rotations=bones_to_rotations(bones), metadata={"source": str(motion.path or motion.name)})
    return glb_bytes(rigid)


def write(path: Path, dance: Exportable) -> None:
    """A dance as ``.glb`` at its output rate, written directly (``write_motions`` makes it atomic)."""
    path.write_bytes(glb_bytes(dance))


def read(path: Path, fps: float | None) -> Motion:
    """A ``.glb`` this package wrote -> its 24 joints at the animation's key rate."""
    document, binary = read_glb(path, max_bytes=MAX_GLB_BYTES)
    name = str(path)
    nodes = document.get("nodes", [])
    nodes = nodes if isinstance(nodes, list) else []
    index = {node["name"]: i for i, node in enumerate(nodes) if isinstance(node, dict) and isinstance(node.get("name"), str)}
    missing = [n for n in JOINT_NAMES if n not in index]
    animations = document.get("animations") or []
    if missing or not animations:
        raise MotionFormatError(f"{name}: not a danceanyway dance (.glb with the SMPL-24 joints and an animation"
                                f"{'; lacks ' + ', '.join(missing[:3]) if missing else ''})")
    times, tracks = _animation_tracks(document, binary, animations[0], name=name)
    if len(times) < 2:
        raise MotionFormatError(f"{name}: its animation has {len(times)} key(s), need at least 2")
    rate = (len(times) - 1) / float(times[-1] - times[0]) if times[-1] > times[0] else 0.0
    rate = float(round(rate)) if abs(rate - round(rate)) < 1e-4 * rate else rate  # float32 key times
    joint_nodes = [index[n] for n in JOINT_NAMES]
    rest_local = [node_local_matrix(nodes[i], name=name, index=i) for i in joint_nodes]
    positions = np.zeros((len(times), NUM_JOINTS, 3))
    glob = np.zeros((len(times), NUM_JOINTS, 3, 3))
    for j, node in enumerate(joint_nodes):
        translation = tracks.get((node, "translation"), np.broadcast_to(rest_local[j][:3, 3], (len(times), 3)))
        quat = tracks.get((node, "rotation"))
        local = (np.broadcast_to(rest_local[j][:3, :3], (len(times), 3, 3)) if quat is None
                 else quat_to_matrix(np.concatenate([quat[:, 3:], quat[:, :3]], axis=1)))
        if j == 0:
            positions[:, 0], glob[:, 0] = translation, local
        else:
            p = PARENTS[j]
            positions[:, j] = positions[:, p] + np.einsum("tij,tj->ti", glob[:, p], translation)
            glob[:, j] = glob[:, p] @ local
    return Motion(name=path.stem, fps=rate, positions=positions, path=path)


def _animation_tracks(document: dict[str, Any], binary: bytes, animation: dict[str, Any], *,
                      name: str) -> tuple[np.ndarray, dict[tuple[int, str], np.ndarray]]:
    """The shared key times and every (node, path) -> (T, k) track of one animation."""
    times: np.ndarray | None = None
    tracks: dict[tuple[int, str], np.ndarray] = {}
    shared: dict[tuple[Any, str], np.ndarray] = {}

    def read(index: Any, what: str, allowed: dict[str, Any]) -> np.ndarray:
        """An accessor, read once however many channels share it (it costs what the file holds)."""
        key = (index if type(index) is int else repr(index), allowed["types"][0])
        if key not in shared:
            values = read_accessor(document, binary, index, name=name, what=what, **allowed)
            if not np.isfinite(values).all():
                raise MotionFormatError(f"{name}: accessor {index} ({what}) holds NaN or infinite values")
            shared[key] = values
        return shared[key]

    try:
        samplers = animation["samplers"]
        for channel in animation["channels"]:
            sampler = samplers[channel["sampler"]]
            target = channel["target"]
            node, kind = target["node"], target["path"]
            if not isinstance(node, int) or isinstance(node, bool) or kind not in _TRACKS:
                continue  # not a joint's translation or rotation: never played, so never read
            keys = read(sampler["input"], "key times", dict(types=("SCALAR",), components=FLOATS))[:, 0]
            if times is None:
                times = keys
            elif keys.shape != times.shape or not np.allclose(keys, times):
                raise MotionFormatError(f"{name}: its animation's channels are keyed at different times")
            tracks[(node, kind)] = read(sampler["output"], f"node {node}'s {kind}", _TRACKS[kind])
    except (KeyError, IndexError, TypeError) as err:
        raise MotionFormatError(f"{name}: its animation is malformed ({err!r})") from None
    if times is None:
        raise MotionFormatError(f"{name}: its animation has no channels")
    for key, values in tracks.items():
        if len(values) != len(times):
            raise MotionFormatError(f"{name}: node {key[0]}'s {key[1]} has {len(values)} keys, not {len(times)}")
    return times, tracks


FORMAT = MotionFormat(name="glb", suffixes=(".glb",), read=read, write=write,
                      describe="a .glb written by danceanyway (glTF binary, SMPL-24 joints)")
