"""A user's rigged character (.glb or .vrm): read once, its bones found, and the dance put on it.

:func:`read_character` is the door: every check of a character happens there, each failure is
one line naming the file, and nothing is written before it passes. It finds the bones by the
common naming schemes (:data:`SCHEMES`: a VRM's own humanoid map, Mixamo, SMPL, Rigify-style
``.L``/``.R``), or by a user's bone map (JSON, SMPL joint or VRM bone -> node name).
:func:`dance_onto` returns the character's file with the dance added as one more animation;
its meshes, materials, skins, extensions and earlier animations are kept as they were, and a
bone it animates that is given by a ``matrix`` is given by the same transform as translation,
rotation and scale (glTF lets no animation target a node with a matrix).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import MotionFormatError, shown
from ..io import as_path, read_json
from ..skeleton import JOINT_INDEX, JOINT_NAMES
from .core import Exportable
from .gltf import (
    BufferBuilder, add_animation, gltf_quaternions, matrix_to_trs, node_label, node_parents, node_world_matrices,
    pack_glb, read_accessor, read_glb,
)
from .retarget import FOOT_JOINTS, REQUIRED_JOINTS, VRM_BONES, Rig, leg_scale, nodes_below, retarget

#: The largest character read (VRM avatars are 5-60 MB; a 200 MB file is refused).
MAX_CHARACTER_BYTES = 128 << 20
CHARACTER_SUFFIXES = (".glb", ".vrm")
ANIMATION_NAME = "danceanyway"

_SIDES = {"left": "left", "right": "right"}
# Mixamo's names (after its "mixamorig:" prefix) for the SMPL joints; "Left" / "Right" variants.
_MIXAMO = {"pelvis": "Hips", "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2", "neck": "Neck",
           "head": "Head", "collar": "Shoulder", "shoulder": "Arm", "elbow": "ForeArm", "wrist": "Hand",
           "hip": "UpLeg", "knee": "Leg", "ankle": "Foot", "foot": "ToeBase"}
# The SMPL FBX names (Meshcapade / SMPL-X add-ons: "Pelvis", "L_Hip", with "m_avg_" or "f_avg_").
_SMPL_FBX = {"pelvis": "Pelvis", "spine1": "Spine1", "spine2": "Spine2", "spine3": "Spine3", "neck": "Neck",
             "head": "Head", "collar": "Collar", "shoulder": "Shoulder", "elbow": "Elbow", "wrist": "Wrist",
             "hand": "Hand", "hip": "Hip", "knee": "Knee", "ankle": "Ankle", "foot": "Foot"}
# Rigify's deform bones (and its metarig's names, without "DEF-").
_RIGIFY = {"pelvis": "spine", "spine1": "spine.001", "spine2": "spine.002", "spine3": "spine.003",
           "neck": "spine.004", "head": "spine.006", "collar": "shoulder", "shoulder": "upper_arm",
           "elbow": "forearm", "wrist": "hand", "hip": "thigh", "knee": "shin", "ankle": "foot", "foot": "toe"}


def _split(joint: str) -> tuple[str | None, str]:
    side, _, base = joint.partition("_")
    return (side, base) if side in _SIDES else (None, joint)


def _scheme(name_of: Callable[[str | None, str], str | None]) -> dict[str, str]:
    """SMPL joint -> the scheme's bone name, from a rule for (side, base)."""
    out = {}
    for joint in JOINT_NAMES:
        side, base = _split(joint)
        name = name_of(side, base)
        if name is not None:
            out[joint] = name
    return out


#: The naming schemes tried, by name: SMPL joint -> node name (compared case-insensitively,
#: after the scheme's own prefixes are taken off).
SCHEMES: dict[str, dict[str, str]] = {
    "mixamo": _scheme(lambda side, base: None if base not in _MIXAMO else
                      (side.capitalize() if side else "") + _MIXAMO[base]),
    "vrm": {joint: bone for joint, bone in VRM_BONES.items()},
    "smpl": {**{j: j for j in JOINT_NAMES}},
    "smpl-fbx": _scheme(lambda side, base: None if base not in _SMPL_FBX else
                        (f"{side[0].upper()}_" if side else "") + _SMPL_FBX[base]),
    "rigify": _scheme(lambda side, base: None if base not in _RIGIFY else
                      _RIGIFY[base] + (f".{side[0].upper()}" if side else "")),
}
_PREFIXES = re.compile(r"^(mixamorig\d*[:_]|def[-_]|org[-_]|[mf]_avg_)", re.IGNORECASE)


def _normal(name: str) -> str:
    """A node name as schemes compare it: lower case, prefixes off, ``_L``/``-L`` as ``.l``."""
    name = _PREFIXES.sub("", name.strip())
    name = re.sub(r"[_\-. ]([lr])$", r".\1", name, flags=re.IGNORECASE)
    return name.lower()


@dataclass(frozen=True)
class Character:
    """A character ready to dance: its file's document and binary chunk, and its rig."""

    path: Path
    document: dict[str, Any]
    binary: bytes
    rig: Rig
    scheme: str  # how its bones were found: a SCHEMES name, "vrm-extension" or "bone map"
    names: dict[int, str]  # SMPL joint -> node name

    def describe(self) -> str:
        return f"{self.path.name}: {len(self.names)} bones by {self.scheme}"


#: The sole: the skinned vertices of the feet within this height (m) of the lowest one at rest,
#: at most ``SOLE_POINTS`` per foot bone (retarget stands the lowest of them on the floor).
SOLE_REACH = 0.05
SOLE_POINTS = 256


def read_character(path: str | Path, *, bone_map: str | Path | None = None) -> Character:
    """A user's character, checked (module docstring); :class:`MotionFormatError` in one line.

    Refused: not a .glb/.vrm, over :data:`MAX_CHARACTER_BYTES`, no skin, no humanoid bones
    (or a required one missing: :data:`~danceanyway.motion.retarget.REQUIRED_JOINTS`), a bone
    map naming a node the file lacks or two joints on one bone, bones under more than one
    root, a malformed hierarchy or node transform, a malformed VRM humanoid, skin or list the
    dance is added to, and legs of no length; each message names the file and the field.
    """
    path = as_path(path, what="a character file")
    if path.suffix.lower() not in CHARACTER_SUFFIXES:
        raise MotionFormatError(f"{path}: a character must be a .glb or .vrm file (glTF binary), not {path.suffix!r}")
    if not path.exists():
        raise MotionFormatError(f"{path}: character not found")
    document, binary = read_glb(path, max_bytes=MAX_CHARACTER_BYTES)
    nodes = document.get("nodes")
    if not isinstance(nodes, list) or not nodes or not all(isinstance(n, dict) for n in nodes):
        raise MotionFormatError(f"{path}: the glTF has no nodes, so no skeleton to dance")
    _check_document(document, path)
    parents = tuple(node_parents(document, name=str(path)))
    joints, scheme = (_from_bone_map(document, Path(bone_map), path) if bone_map is not None
                      else _find_bones(document, path))
    missing = [j for j in REQUIRED_JOINTS if JOINT_INDEX[j] not in joints]
    if missing:
        raise MotionFormatError(f"{path}: no bone for {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''} "
                                f"(bones found by {scheme}); name them in a --bone-map JSON file")
    _check_one_root(joints, parents, path, nodes)
    rest = node_world_matrices(document, name=str(path))
    rig = Rig(parents=parents, rest_world=rest, joints=joints,
              soles=_foot_points(document, binary, rest, joints, path=path))
    _check_rest(rig, path, nodes)
    return Character(path=path, document=document, binary=binary, rig=rig, scheme=scheme,
                     names={j: str(nodes[k].get("name", k)) for j, k in joints.items()})


def _foot_points(document: dict[str, Any], binary: bytes, rest: np.ndarray, joints: dict[int, int], *,
                 path: Path) -> dict[int, np.ndarray]:
    """The soles of the character's feet: per mapped foot node (ankle, toe), the rest offsets
    (m, in the node's rest axes) of the skinned vertices that node carries most, of those within
    :data:`SOLE_REACH` of the lowest rest vertex, at most :data:`SOLE_POINTS` of them (a skinned
    vertex's rest position is in world space when the bind pose is the rest pose, glTF 3.7.3).
    Empty for a character whose skin has no such vertices."""
    feet = {k for j, k in joints.items() if j in FOOT_JOINTS}
    points: dict[int, list[np.ndarray]] = {}
    for node in document.get("nodes") or []:
        skin = _list_item(document.get("skins"), node.get("skin"))
        mesh = _list_item(document.get("meshes"), node.get("mesh"))
        if not isinstance(skin, dict) or not isinstance(mesh, dict):
            continue
        for primitive in mesh.get("primitives") or []:
            attributes = primitive.get("attributes", {}) if isinstance(primitive, dict) else {}
            if not all(k in attributes for k in ("POSITION", "JOINTS_0", "WEIGHTS_0")):
                continue
            pos, slot, weight = (read_accessor(document, binary, attributes[k], name=str(path), what=k)
                                 for k in ("POSITION", "JOINTS_0", "WEIGHTS_0"))
            carrier = slot[np.arange(len(slot)), np.argmax(weight, axis=1)].astype(np.int64)
            nodes = np.asarray(skin["joints"])[np.clip(carrier, 0, len(skin["joints"]) - 1)]
            for k in feet:
                points.setdefault(k, []).append(pos[nodes == k])
    found = {k: np.concatenate(v) for k, v in points.items() if sum(len(p) for p in v)}
    if not found:
        return {}
    floor = min(float(p[:, 1].min()) for p in found.values())
    out = {}
    for k, p in found.items():
        p = p[p[:, 1] <= floor + SOLE_REACH]
        p = p[np.linspace(0, len(p) - 1, min(len(p), SOLE_POINTS)).astype(np.int64)] if len(p) else p
        axes = np.linalg.norm(rest[k][:3, :3], axis=0, keepdims=True)
        if len(p) and axes.min() > 1e-9:
            out[k] = (p - rest[k][:3, 3]) @ (rest[k][:3, :3] / axes)
    return out


def _list_item(items: Any, index: Any) -> Any:
    """``items[index]`` of a JSON list, or None for anything else."""
    if isinstance(items, list) and isinstance(index, int) and not isinstance(index, bool) and 0 <= index < len(items):
        return items[index]
    return None


def _check_document(document: dict[str, Any], path: Path) -> None:
    """The parts of the document a dance is added to, and its skins: lists of objects (a skin's
    ``joints`` a list of node indices); MotionFormatError naming the file and the field."""
    skins = document.get("skins")
    if not skins:
        raise MotionFormatError(f"{path}: the character has no skin (no skinned mesh bound to a skeleton); "
                                f"export it with its armature and skinning")
    for key in ("skins", "buffers", "bufferViews", "accessors", "animations"):
        value = document.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise MotionFormatError(f"{path}: {key} {shown(value)} is not a list of objects")
    count = len(document["nodes"])
    for k, skin in enumerate(skins):
        joints = skin.get("joints")
        if not isinstance(joints, list) or not joints or not all(isinstance(j, int) and not isinstance(j, bool)
                                                                  and 0 <= j < count for j in joints):
            raise MotionFormatError(f"{path}: skin {k}'s joints {shown(joints)} is not a list of node indices "
                                    f"(0 to {count - 1})")


def _check_rest(rig: Rig, path: Path, nodes: list[dict]) -> None:
    """What retargeting divides by: legs of some length, and an invertible transform above the hips."""
    leg_scale(rig, name=str(path))
    hips = rig.joints[JOINT_INDEX["pelvis"]]
    parent = rig.parents[hips]
    if parent >= 0 and not np.linalg.svd(rig.rest_world[parent, :3, :3], compute_uv=False).min() > 1e-9:
        raise MotionFormatError(f"{path}: {node_label(parent, nodes[parent])} above the hips has a zero scale "
                                f"(its rest transform cannot be inverted)")


def _find_bones(document: dict[str, Any], path: Path) -> tuple[dict[int, int], str]:
    """The VRM extension's humanoid map if there is one, else the scheme that finds the most bones."""
    vrm = _vrm_extension_bones(document, path)
    if vrm:
        return vrm, "vrm-extension"
    by_name: dict[str, int] = {}
    for k, node in enumerate(document["nodes"]):
        by_name.setdefault(_normal(str(node.get("name", ""))), k)
    best: tuple[dict[int, int], str] = ({}, "")
    for scheme, names in SCHEMES.items():
        found = {JOINT_INDEX[j]: by_name[_normal(n)] for j, n in names.items() if _normal(n) in by_name}
        if len(found) > len(best[0]):
            best = (found, scheme)
    if len(best[0]) < 2:
        raise MotionFormatError(
            f"{path}: no humanoid bones found (looked for VRM, Mixamo, SMPL and Rigify names, e.g. "
            f"'mixamorig:Hips', 'hips', 'pelvis', 'thigh.L'); give a --bone-map JSON file")
    return best


def _object(value: Any, where: str, path: Path, kind: type = dict) -> Any:
    """``value`` if it is of ``kind`` (or absent: None); MotionFormatError naming the field otherwise."""
    if value is None or isinstance(value, kind):
        return value
    raise MotionFormatError(f"{path}: {where} {shown(value)} is not {'an object' if kind is dict else 'a list'}")


def _vrm_extension_bones(document: dict[str, Any], path: Path) -> dict[int, int]:
    """SMPL joint -> node from a VRM 1.0 (``VRMC_vrm``) or 0.x (``VRM``) humanoid, each field
    checked (one line naming it); {} when the file has neither."""
    extensions = _object(document.get("extensions"), "extensions", path) or {}
    count = len(document["nodes"])
    bones: dict[str, int] = {}
    for key, listed in (("VRMC_vrm", False), ("VRM", True)):
        vrm = _object(extensions.get(key), f"extensions.{key}", path)
        humanoid = _object((vrm or {}).get("humanoid"), f"extensions.{key}.humanoid", path)
        where = f"extensions.{key}.humanoid.humanBones"
        human = _object((humanoid or {}).get("humanBones"), where, path, list if listed else dict)
        if not human or bones:
            continue
        entries = ([(f"{where}[{i}]", v, v.get("bone") if isinstance(v, dict) else None) for i, v in enumerate(human)]
                   if listed else [(f"{where}.{b}", v, b) for b, v in human.items()])
        for field, entry, bone in entries:
            _object(entry, field, path)
            if listed and not isinstance(bone, str):
                raise MotionFormatError(f"{path}: {field}.bone {shown(bone)} is not a bone name")
            node = entry.get("node")
            if not (isinstance(node, int) and not isinstance(node, bool) and 0 <= node < count):
                raise MotionFormatError(f"{path}: {field}.node {shown(node)} is not a node index (0 to {count - 1})")
            bones[bone] = node
    joints = {JOINT_INDEX[j]: bones[b] for j, b in VRM_BONES.items() if b in bones}
    _check_distinct(joints, f"{path}: its VRM humanoid", document["nodes"])
    return joints


def _check_distinct(joints: dict[int, int], where: str, nodes: list[dict]) -> None:
    """One SMPL joint per bone: two joints on one bone would move it twice."""
    seen: dict[int, int] = {}
    for j, k in joints.items():
        if k in seen:
            raise MotionFormatError(f"{where} puts {JOINT_NAMES[seen[k]]} and {JOINT_NAMES[j]} on one bone, "
                                    f"{node_label(k, nodes[k])}")
        seen[k] = j


def _from_bone_map(document: dict[str, Any], bone_map: Path, path: Path) -> tuple[dict[int, int], str]:
    """A user's map: {SMPL joint or VRM bone: node name}; every name must exist in the file."""
    mapping = read_json(bone_map, what="bone map", missing="bone map not found")
    if not isinstance(mapping, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in mapping.items()):
        raise MotionFormatError(f"{bone_map}: a bone map must be a JSON object of names, "
                                f'e.g. {{"pelvis": "Hips", "left_knee": "Knee_L"}}')
    vrm_to_joint = {b: j for j, b in VRM_BONES.items()}
    by_name = {n["name"]: k for k, n in enumerate(document["nodes"]) if isinstance(n.get("name"), str)}
    joints: dict[int, int] = {}
    for key, node_name in mapping.items():
        joint = key if key in JOINT_INDEX else vrm_to_joint.get(key)
        if joint is None:
            raise MotionFormatError(f"{bone_map}: {shown(key)} is neither an SMPL joint ({JOINT_NAMES[0]}, ...) "
                                    f"nor a VRM humanoid bone (hips, ...)")
        if node_name not in by_name:
            raise MotionFormatError(f"{bone_map}: {shown(key)} names bone {shown(node_name)}, "
                                    f"which {path.name} does not have")
        if JOINT_INDEX[joint] in joints:
            raise MotionFormatError(f"{bone_map}: {joint} is named twice (as itself and as its VRM bone)")
        joints[JOINT_INDEX[joint]] = by_name[node_name]
    _check_distinct(joints, str(bone_map), document["nodes"])
    return joints, "bone map"


def _check_one_root(joints: dict[int, int], parents: tuple[int, ...], path: Path, nodes: list[dict]) -> None:
    """Every mapped bone below the hips, in one hierarchy."""
    hips = joints[JOINT_INDEX["pelvis"]]
    below = set(nodes_below(hips, parents))
    for j, k in joints.items():
        if k not in below:
            raise MotionFormatError(f"{path}: bone {node_label(k, nodes[k])} ({JOINT_NAMES[j]}) is not under the hips, "
                                    f"{node_label(hips, nodes[hips])}: the skeleton has more than one root")


def dance_onto(character: Character, dance: Exportable) -> bytes:
    """The character's file with the dance added as the animation ``danceanyway`` (module docstring)."""
    document = dict(character.document)
    document["nodes"] = [dict(n) for n in document["nodes"]]
    document["animations"] = list(document.get("animations") or [])
    document["accessors"] = list(document.get("accessors") or [])
    document["bufferViews"] = list(document.get("bufferViews") or [])
    buffers = [dict(b) for b in (document.get("buffers") or [{"byteLength": 0}])]
    if "uri" in buffers[0]:
        raise MotionFormatError(f"{character.path}: its first buffer is an external file; "
                                f"re-export the character as one self-contained .glb")
    document["buffers"] = buffers
    builder = BufferBuilder(document, binary=character.binary)
    local, hips = retarget(character.rig, dance.rotations, dance.joints[:, 0])
    nodes = sorted(local)
    channels = [(character.rig.joints[0], "translation", hips)] + [
        (k, "rotation", gltf_quaternions(local[k][:, None])[:, 0]) for k in nodes]
    for k in {character.rig.joints[0], *nodes}:  # an animated node is TRS, never a matrix (glTF 3.5.3)
        if "matrix" in document["nodes"][k]:
            document["nodes"][k].update(matrix_to_trs(document["nodes"][k].pop("matrix")))
    add_animation(document, builder, name=ANIMATION_NAME, times=np.arange(len(dance.joints)) / dance.fps,
                  channels=channels)
    return pack_glb(document, builder.binary())
