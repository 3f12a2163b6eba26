"""The dance on a character: glb, vrma, retarget, and the viewer's mannequin, checked by clients
nobody here wrote (the Khronos glTF-Validator, Blender's importer, three.js and three-vrm)."""

from __future__ import annotations

import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from danceanyway import retarget
from danceanyway.cli import main
from danceanyway.errors import ConfigError, MotionFormatError
from danceanyway.motion import read_motion
from danceanyway.skeleton import JOINT_NAMES, PARENTS
from fixtures.browser import headless_chromium
from fixtures.characters import (
    MIXAMO, RIGIFY, SMPL, TPOSE_BODY, VRM, PARENT, make_character, moving_dance, play_nodes, read_glb, rest_world,
)
from fixtures.cli import REPO

NODE_MODULES = Path(os.environ.get("DANCEANYWAY_NODE_MODULES", REPO / ".ci" / "node" / "node_modules"))
JS = REPO / "tests" / "js"
# The offsets of a branching joint besides its own bone (pelvis -> hips, chest -> collars):
# the rigid part's shape, which differs from rig to rig (see test_retargeted_bones_*). The
# pelvis' and chest's own bones (to the spine, to the neck) follow the dance like any other.
BRANCH = {"left_hip", "right_hip", "left_collar", "right_collar"}


@pytest.fixture(scope="module")
def dance():
    return moving_dance(frames=90, fps=30)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


# ---------------------------------------------------------------------------------------- glb

def test_glb_holds_the_skeleton_mannequin_and_the_dance(tmp_path, dance):
    path = dance.save(tmp_path / "d.glb")
    document, _ = read_glb(path)
    names = [n.get("name") for n in document["nodes"]]
    assert names[:24] == list(JOINT_NAMES)
    (skin,) = document["skins"]
    assert skin["joints"] == list(range(24))
    (mesh,) = document["meshes"]
    vertices = document["accessors"][mesh["primitives"][0]["attributes"]["POSITION"]]["count"]
    assert 300 <= vertices <= 5000
    (animation,) = document["animations"]
    assert document["accessors"][animation["samplers"][0]["input"]]["count"] == len(dance.joints)
    assert document["asset"]["extras"]["danceanyway"]["seed"] == 0
    for frame in (0, 45, 89):
        played = play_nodes(path, frame)
        got = np.array([played[n] for n in JOINT_NAMES])
        assert np.abs(got - dance.joints[frame]).max() < 1e-4, frame


def test_glb_reads_back_as_the_same_joints(tmp_path, dance):
    motion = read_motion(dance.save(tmp_path / "d.glb"))
    assert motion.fps == 30
    assert np.abs(motion.joints - dance.joints).max() < 1e-4


def test_mannequin_weights_bend_smoothly():
    from danceanyway.motion.mannequin import mannequin

    mesh = mannequin()
    assert np.allclose(mesh.weights.sum(axis=1), 1, atol=1e-6)
    blended = (mesh.weights > 0.01).sum(axis=1)
    assert (blended >= 2).mean() > 0.2  # joints blend into their neighbours, not rigid pieces
    assert set(np.unique(mesh.joints[mesh.weights > 0])) == set(range(24))  # every joint moves skin
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1, atol=1e-5)


def test_convert_writes_glb_and_vrma(tmp_path, dance):
    source = dance.save(tmp_path / "d.npz")
    assert main(["convert", str(source), "-o", str(tmp_path / "out"), "--format", "glb,vrma", "--quiet"]) == 0
    assert {p.name for p in (tmp_path / "out").iterdir()} == {"d.glb", "d.vrma"}
    document, _ = read_glb(tmp_path / "out" / "d.vrma")
    bones = document["extensions"]["VRMC_vrm_animation"]["humanoid"]["humanBones"]
    assert {"hips", "spine", "chest", "upperChest", "neck", "head", "leftUpperArm", "rightLowerLeg",
            "leftToes"} <= set(bones)
    assert "meshes" not in document


def test_vrma_bones_point_where_the_dancers_bones_point(tmp_path, dance):
    path = dance.save(tmp_path / "d.vrma")
    document, _ = read_glb(path)
    bones = document["extensions"]["VRMC_vrm_animation"]["humanoid"]["humanBones"]
    node_name = {b: document["nodes"][v["node"]]["name"] for b, v in bones.items()}
    rest = play_nodes(path, 0)
    for frame in (0, 45, 89):
        played = play_nodes(path, frame)
        for j in range(1, 24):
            if SMPL[j] in BRANCH or SMPL[j] == "left_hand" or SMPL[j] == "right_hand":
                continue
            a = played[JOINT_NAMES[j]] - played[JOINT_NAMES[PARENTS[j]]]
            assert _angle(a, dance.joints[frame, j] - dance.joints[frame, PARENTS[j]]) < 0.5, (frame, SMPL[j])
    assert set(node_name.values()) <= set(JOINT_NAMES) and rest


# ---------------------------------------------------------------------------------------- retarget

CHARACTERS = {
    "mixamo-a-pose-cm": dict(names=MIXAMO, pose="A", prefix="mixamorig:", armature_scale=0.01),
    "vrm": dict(names=VRM, vrm=True, bone_axes=False),
    "rigify-a-pose": dict(names=RIGIFY, pose="A", prefix="DEF-"),
}


@pytest.mark.parametrize("kind", sorted(CHARACTERS))
def test_retargeted_bones_follow_the_dance(tmp_path, dance, kind):
    spec = CHARACTERS[kind]
    character = make_character(tmp_path / "c.glb", **spec)
    out = retarget(dance, onto=character, out=tmp_path / "out.glb")
    name = {j: spec.get("prefix", "") + spec["names"][j] for j in spec["names"]}
    branch_error: dict[str, list[float]] = {}
    for frame in (0, 45, 89):
        played = play_nodes(out, frame, animation="danceanyway")
        for j in range(1, 24):
            child, parent = SMPL[j], SMPL[PARENT[j]]
            if child not in name or parent not in name:
                continue
            error = _angle(played[name[child]] - played[name[parent]], dance.joints[frame, j] - dance.joints[frame, PARENT[j]])
            if child in BRANCH:
                branch_error.setdefault(child, []).append(error)
            else:
                assert error < 2.0, (kind, frame, child, error)
    # A branch keeps the character's own shape: its error is the rest-shape difference, constant.
    for child, errors in branch_error.items():
        assert max(errors) - min(errors) < 1.0 and max(errors) < 35, (child, errors)
    # Over the floor the hips follow the pelvis path, scaled by the legs (the test body's are
    # 1.095x SMPL's); in height they stand the character's own lowest foot point where the
    # dance's lowest foot joint is, scaled (issue 32: its proportions and its soles no longer
    # lift it off the floor or sink it).
    for frame in (0, 45, 89):
        played = play_nodes(out, frame, animation="danceanyway")
        np.testing.assert_allclose(played[name["pelvis"]][[0, 2]], dance.joints[frame, 0, [0, 2]] * 0.89 / 0.8134,
                                   atol=0.01 * (1 + np.abs(dance.joints[frame, 0, [0, 2]]).max()))
        feet = [j for j in ("left_ankle", "right_ankle", "left_foot", "right_foot") if j in name]
        lowest = min(played[name[j]][1] for j in feet)
        dance_lowest = min(dance.joints[frame, SMPL.index(j), 1] for j in feet)
        # the mesh's lowest foot point is there (the joint at most a test triangle above it)
        assert -1e-3 <= lowest - dance_lowest * 0.89 / 0.8134 <= 0.035, (kind, frame)


def _as_matrices(path: Path) -> Path:
    """The character with every node's translation, rotation and scale written as one ``matrix``."""
    from danceanyway.motion.gltf import node_local_matrix, pack_glb

    document, binary = read_glb(path)
    for k, node in enumerate(document["nodes"]):
        matrix = node_local_matrix(node, name="test", index=k)
        for field in ("translation", "rotation", "scale"):
            node.pop(field, None)
        node["matrix"] = [float(v) for v in matrix.T.ravel()]
    out = path.with_name("matrices-" + path.name)
    out.write_bytes(pack_glb(document, binary))
    return out


def test_a_bone_given_by_a_matrix_is_animated_as_translation_rotation_and_scale(tmp_path, dance):
    """glTF forbids a track on a node with a ``matrix`` (the earlier helper's note: a mapped
    bone defined by one still got a rotation track). Such a node is written as the same
    transform in TRS: the rest pose, the tracks and the played bones are those of the same
    character written in TRS, and nodes nobody animates keep their matrix."""
    from danceanyway.motion.gltf import node_local_matrices

    trs = make_character(tmp_path / "c.glb", **CHARACTERS["mixamo-a-pose-cm"])
    matrices = _as_matrices(trs)
    want = retarget(dance, onto=trs, out=tmp_path / "trs.glb")
    got = retarget(dance, onto=matrices, out=tmp_path / "matrices.glb")
    document, _ = read_glb(got)
    animated = {c["target"]["node"] for a in document["animations"] for c in a["channels"]}
    assert animated and not any("matrix" in document["nodes"][k] for k in animated)
    assert all("matrix" in n for k, n in enumerate(document["nodes"]) if k not in animated)
    np.testing.assert_allclose(node_local_matrices(document["nodes"], name="got"),
                               node_local_matrices(read_glb(want)[0]["nodes"], name="want"), atol=1e-12)
    for frame in (0, 45, 89):
        played, expected = play_nodes(got, frame, animation="danceanyway"), play_nodes(want, frame, animation="danceanyway")
        for name in expected:
            np.testing.assert_allclose(played[name], expected[name], atol=1e-9, err_msg=f"{frame} {name}")


def test_retarget_keeps_the_character(tmp_path, dance):
    character = make_character(tmp_path / "c.glb", **CHARACTERS["mixamo-a-pose-cm"])
    before, before_bin = read_glb(character)
    out = retarget(dance, onto=character, out=tmp_path / "out.glb")
    after, after_bin = read_glb(out)
    for key in ("meshes", "materials", "skins"):
        assert after[key] == before[key]
    assert [n["name"] for n in after["nodes"]] == [n["name"] for n in before["nodes"]]
    assert after_bin[:len(before_bin)] == before_bin
    assert [a["name"] for a in after["animations"]] == ["danceanyway"]


def _with_extra_bones(document: dict, count: int) -> None:
    """A twist bone (turned 30 degrees) between the chest and the neck, and ``count`` bones no
    scheme maps: half a chain below the index finger, half leaves on the head."""
    nodes = document["nodes"]
    index = {n.get("name"): i for i, n in enumerate(nodes)}
    chest, neck = index["Spine2"], index["Neck"]
    nodes[chest]["children"].remove(neck)
    nodes.append({"name": "NeckTwist", "rotation": [0.0, float(np.sin(np.pi / 12)), 0.0, float(np.cos(np.pi / 12))],
                  "children": [neck]})
    nodes[chest]["children"].append(len(nodes) - 1)
    twist = np.array([[np.cos(np.pi / 6), 0, -np.sin(np.pi / 6)], [0, 1, 0], [np.sin(np.pi / 6), 0, np.cos(np.pi / 6)]])
    from fixtures.characters import matrix_quat, quat_matrix  # the neck keeps its world rest pose

    nodes[neck]["rotation"] = matrix_quat(twist @ quat_matrix(nodes[neck]["rotation"]))
    nodes[neck]["translation"] = [float(v) for v in twist @ np.asarray(nodes[neck]["translation"])]
    end = index["LeftHandIndex1"]
    for i in range(count):
        nodes.append({"name": f"Extra{i}", "translation": [0.0, 0.001, 0.0]})
        parent = end if i < count // 2 else index["Head"]
        nodes[parent].setdefault("children", []).append(len(nodes) - 1)
        end = len(nodes) - 1 if i < count // 2 else end


def test_retarget_writes_tracks_only_for_the_bones_it_moves(tmp_path):
    """Issue 33 (4): every node under the hips got a rotation track, rest pose or not (1,000
    extra bones and a 10-minute dance: 3.2 GB and a 295 MB file). Now the mapped bones get
    tracks, and a thousand extra bones cost neither memory nor bytes."""
    import tracemalloc

    dance = moving_dance(frames=600, fps=30)
    plain = make_character(tmp_path / "plain.glb", names=MIXAMO)
    extra = _edited(make_character(tmp_path / "extra.glb", names=MIXAMO), lambda d: _with_extra_bones(d, 1000))
    peaks, added = {}, {}
    for name, character in (("plain", plain), ("extra", extra)):
        tracemalloc.start()
        out = retarget(dance, onto=character, out=tmp_path / f"out_{name}.glb")
        peaks[name] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        added[name] = out.stat().st_size - character.stat().st_size
        document, _ = read_glb(out)
        channels = document["animations"][-1]["channels"]
        moved = {document["nodes"][c["target"]["node"]]["name"] for c in channels}
        assert moved == set(MIXAMO.values()), moved - set(MIXAMO.values())
        assert sum(c["target"]["path"] == "translation" for c in channels) == 1
    assert abs(added["extra"] - added["plain"]) < 1000, added  # the dance's bytes, whatever the bones
    assert peaks["extra"] < peaks["plain"] + (8 << 20), peaks  # 1000 tracks of 600 frames were 60 MB more
    # The bones still follow the dance through the twist bone, and an end bone rides its parent.
    out = tmp_path / "out_extra.glb"
    for frame in (0, 300, 599):
        played = play_nodes(out, frame, animation="danceanyway")
        for child, parent in (("Head", "Neck"), ("Neck", "Spine2"), ("LeftForeArm", "LeftArm")):
            j, p = SMPL.index(next(k for k, v in MIXAMO.items() if v == child)), SMPL.index(
                next(k for k, v in MIXAMO.items() if v == parent))
            assert _angle(played[child] - played[parent], dance.joints[frame, j] - dance.joints[frame, p]) < 2.0
        assert abs(np.linalg.norm(played["HeadTop_End"] - played["Head"]) - 0.18) < 1e-5


def test_retarget_cli_and_bone_map(tmp_path, dance, capsys):
    custom = {"pelvis": "Root_M", "left_hip": "Hip_L"}
    names = {**MIXAMO, **custom}
    character = make_character(tmp_path / "c.glb", names=names)
    bone_map = tmp_path / "map.json"
    bone_map.write_text(json.dumps({j: n for j, n in names.items()}))
    source = dance.save(tmp_path / "d.npz")
    args = ["retarget", str(source), "--onto", str(character), "-o", str(tmp_path / "out.glb"), "--bone-map", str(bone_map)]
    assert main(args) == 0
    assert "danceanyway" in [a["name"] for a in read_glb(tmp_path / "out.glb")[0]["animations"]]
    capsys.readouterr()
    assert main(args) == 1
    assert "already exists" in capsys.readouterr().err


def _bad(tmp_path: Path, case: str) -> tuple[Path, Path | None]:
    if case == "no skin":
        return make_character(tmp_path / "c.glb", names=MIXAMO, skin=False), None
    if case == "no humanoid bones":
        return make_character(tmp_path / "c.glb", names={j: f"bone{i}" for i, j in enumerate(SMPL)}), None
    if case == "two roots":
        return make_character(tmp_path / "c.glb", names=MIXAMO, second_root=True), None
    if case == "bone map names missing bones":
        bone_map = tmp_path / "map.json"
        bone_map.write_text(json.dumps({"pelvis": "NoSuchBone"}))
        return make_character(tmp_path / "c.glb", names=MIXAMO), bone_map
    if case == "children 5":  # issue 33: an internal error
        return _edited(make_character(tmp_path / "c.glb", names=MIXAMO), lambda d: d["nodes"][3].update(children=5)), None
    if case == "a cycle":
        def cycle(document):
            hips = next(i for i, n in enumerate(document["nodes"]) if n.get("name") == "Hips")
            document["nodes"][document["nodes"][hips]["children"][0]]["children"].append(hips)
        return _edited(make_character(tmp_path / "c.glb", names=MIXAMO), cycle), None
    if case == "200 MB":
        big = tmp_path / "c.glb"
        with open(big, "wb") as fh:
            fh.truncate(200 << 20)
        return big, None
    if case == "not glTF":
        path = tmp_path / "c.glb"
        path.write_bytes(b"not a glb at all, just text" * 10)
        return path, None
    raise AssertionError(case)


def _edited(path: Path, change) -> Path:
    """A character file rewritten with ``change(document)`` applied to its JSON."""
    from danceanyway.motion.gltf import pack_glb, unpack_glb

    document, binary = unpack_glb(path.read_bytes(), name=str(path))
    change(document)
    path.write_bytes(pack_glb(document, binary))
    return path


@pytest.mark.parametrize("case", ["no skin", "no humanoid bones", "two roots", "bone map names missing bones",
                                  "200 MB", "not glTF", "children 5", "a cycle"])
def test_bad_characters_get_one_line_and_nothing_is_written(tmp_path, dance, case):
    character, bone_map = _bad(tmp_path, case)
    out = tmp_path / "out.glb"
    with pytest.raises(MotionFormatError) as err:
        retarget(dance, onto=character, out=out, bone_map=bone_map)
    message = str(err.value)
    assert "\n" not in message and (character.name in message or "map.json" in message), message
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["c.glb"] + (["map.json"] if bone_map else []))


def test_a_long_chain_of_bones_is_walked_once(tmp_path):
    """Issue 33 (3): a 30k-node chain took 23 s to read and a 100k-node chain over 300 s (every
    node walked up to its root); one walk down the hierarchy reads 100k nodes in about 3 s."""
    from danceanyway.motion.character import read_character

    def chain(document):
        nodes = document["nodes"]
        end = next(i for i, n in enumerate(nodes) if n.get("name") == "Head")
        for i in range(100_000):
            nodes.append({"name": f"chain{i}", "translation": [0.0, 0.001, 0.0]})
            nodes[end].setdefault("children", []).append(len(nodes) - 1)
            end = len(nodes) - 1

    path = _edited(make_character(tmp_path / "c.glb", names=MIXAMO), chain)
    start = time.perf_counter()
    character = read_character(path)
    took = time.perf_counter() - start
    assert len(character.rig.parents) > 100_000 and character.rig.parents[-1] == len(character.rig.parents) - 2
    assert np.isclose(np.linalg.norm(character.rig.rest_world[-1, :3, 3] - character.rig.rest_world[-100_000, :3, 3]),
                      99.999)  # 99 999 links of 1 mm along the head
    assert took < 30, took  # linear: about 3 s here; the old walk took minutes


def _node(document: dict, name: str) -> dict:
    return next(n for n in document["nodes"] if n.get("name") == name)


def _vrm(document: dict, value) -> None:
    document.setdefault("extensions", {})["VRMC_vrm"] = value


def _legs_of_no_length(document: dict) -> None:
    for name in ("LeftLeg", "LeftFoot", "RightLeg", "RightFoot"):
        _node(document, name)["translation"] = [0.0, 0.0, 0.0]
    for name in ("LeftUpLeg", "RightUpLeg"):
        _node(document, name)["translation"] = [0.0, 0.0, 0.0]


# Issue 33 (7, 8, 13): each was an internal error, a RuntimeWarning or silently accepted.
MALFORMED = {
    "matrix of 15": (lambda d: _node(d, "Spine").update(matrix=[1.0] * 15), r"node \d+ 'Spine': matrix .* is not 16 finite"),
    "matrix a string": (lambda d: _node(d, "Spine").update(matrix="eye"), r"'Spine': matrix 'eye' is not 16"),
    "matrix nested": (lambda d: _node(d, "Spine").update(matrix=np.eye(4).tolist()), r"'Spine': matrix \[\[1\.0"),
    "rotation of 3": (lambda d: _node(d, "Neck").update(rotation=[0, 0, 1]), r"'Neck': rotation \[0, 0, 1\] is not a unit"),
    "rotation a string": (lambda d: _node(d, "Neck").update(rotation="up"), r"'Neck': rotation 'up' is not a unit"),
    "rotation NaN": (lambda d: _node(d, "Neck").update(rotation=[float("nan"), 0, 0, 1]), r"'Neck': rotation \[nan"),
    "rotation 1e300": (lambda d: _node(d, "Neck").update(rotation=[1e300, 0, 0, 1]), r"'Neck': rotation \[1e\+300"),
    "translation a string": (lambda d: _node(d, "Hips").update(translation="0 1 0"), r"'Hips': translation '0 1 0'"),
    "translation inf": (lambda d: _node(d, "LeftLeg").update(translation=[0, float("inf"), 0]),
                        r"'LeftLeg': translation \[0, inf, 0\] is not 3 finite numbers"),
    "scale NaN": (lambda d: _node(d, "LeftArm").update(scale=[1, float("nan"), 1]), r"'LeftArm': scale \[1, nan, 1\]"),
    "scales past float range": (lambda d: [n.update(scale=[1e7] * 3) for n in d["nodes"]],
                                r"rest transform is out of range"),
    "VRMC_vrm a list": (lambda d: _vrm(d, []), r"extensions\.VRMC_vrm \[\] is not an object"),
    "humanoid a string": (lambda d: _vrm(d, {"humanoid": "yes"}), r"extensions\.VRMC_vrm\.humanoid 'yes' is not"),
    "VRM 0.x humanoid a list": (lambda d: d.setdefault("extensions", {}).update(VRM={"humanoid": []}),
                                r"extensions\.VRM\.humanoid \[\] is not an object"),
    "unhashable bone name": (lambda d: d.setdefault("extensions", {}).update(
        VRM={"humanoid": {"humanBones": [{"bone": ["hips"], "node": 1}]}}),
        r"humanBones\[0\]\.bone \['hips'\] is not a bone name"),
    "node true": (lambda d: _vrm(d, {"humanoid": {"humanBones": {"hips": {"node": True}}}}),
                  r"humanBones\.hips\.node True is not a node index"),
    "two VRM bones on one node": (lambda d: _vrm(d, {"humanoid": {"humanBones": {"hips": {"node": 1}, "spine": {"node": 1}}}}),
                                  r"its VRM humanoid puts pelvis and spine1 on one bone"),
    "skins yes": (lambda d: d.update(skins="yes"), r"skins 'yes' is not a list of objects"),
    "skin joints 5": (lambda d: d["skins"][0].update(joints=5), r"skin 0's joints 5 is not a list of node indices"),
    "animations a string": (lambda d: d.update(animations="dance"), r"animations 'dance' is not a list of objects"),
    "legs of no length": (_legs_of_no_length, r"the character's legs have no length"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_characters_are_one_line_naming_the_file_and_the_field(tmp_path, dance, case, recwarn):
    change, expected = MALFORMED[case]
    character = _edited(make_character(tmp_path / "c.glb", names=MIXAMO), change)
    with pytest.raises(MotionFormatError, match=rf"^{tmp_path / 'c.glb'}: .*{expected}") as err:
        retarget(dance, onto=character, out=tmp_path / "out.glb")
    assert "\n" not in str(err.value) and len(str(err.value)) < 300
    assert not (tmp_path / "out.glb").exists()
    assert [str(w.message) for w in recwarn] == []  # no numpy RuntimeWarning reaches the user


def test_a_bone_map_sending_two_joints_to_one_bone_is_refused(tmp_path, dance):
    character = make_character(tmp_path / "c.glb", names=MIXAMO)
    bone_map = tmp_path / "map.json"
    bone_map.write_text(json.dumps({**{j: MIXAMO[j] for j in MIXAMO}, "left_hip": "LeftUpLeg", "right_hip": "LeftUpLeg"}))
    with pytest.raises(MotionFormatError, match=r"map\.json puts left_hip and right_hip on one bone, node \d+ 'LeftUpLeg'"):
        retarget(dance, onto=character, out=tmp_path / "out.glb", bone_map=bone_map)
    bone_map.write_text(json.dumps({**{j: MIXAMO[j] for j in MIXAMO}, "hips": "Hips"}))
    with pytest.raises(MotionFormatError, match=r"map\.json: pelvis is named twice"):
        retarget(dance, onto=character, out=tmp_path / "out.glb", bone_map=bone_map)


_FIELD_VALUES = [None, True, 0, 1, -1, 5, 1.5, 1e300, float("nan"), float("inf"), -float("inf"), 10 ** 400, "x", "",
                 [], [0], [0, 0], [0, 0, 0], [0, 0, 0, 1], [1.0] * 16, [[1, 0], [0, 1]], {"a": 1}, ["1", "2", "3"],
                 [1e300, 0, 0], [0, 0, 0, 1e300], [float("nan")] * 4, [True, False, True], [1e-300] * 3, [0.0] * 3]
# Values a field may well have: a dance must come of them, or a line naming the file.
_PLAUSIBLE = {"translation": [[0, 0, 0], [1e6, 0, 0], [1e-300, 0, 0]], "rotation": [[0, 0, 0, -1], [0.5, 0.5, 0.5, 0.5]],
              "scale": [[0, 0, 0], [-1, 1, 1], [1e7] * 3, [1e-7] * 3], "matrix": [[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1],
                                                                     [0] * 16], "name": ["Hips", "", "x" * 10000], "children": [[]]}
_NODE_FIELDS = ["matrix", "rotation", "translation", "scale", "children", "name"]
_DOCUMENT_FIELDS = ["skins", "extensions", "buffers", "bufferViews", "accessors", "animations"]


def test_any_corrupted_field_is_danced_or_one_line_naming_the_file(tmp_path, dance):
    """A seeded generator over every node field and the document's lists (values of every JSON
    type, NaN, inf, 1e300, 400-digit integers, wrong lengths): ``retarget`` either writes a
    dancing character or refuses in one line naming the file, with no other error and no warning."""
    import warnings

    rng = np.random.default_rng(33)
    base = make_character(tmp_path / "base.glb", names=MIXAMO)
    danced, refused = 0, 0
    for case in range(120):
        path = tmp_path / f"c{case}.glb"
        path.write_bytes(base.read_bytes())

        def corrupt(document):
            for _ in range(rng.integers(1, 3)):
                value = _FIELD_VALUES[rng.integers(len(_FIELD_VALUES))]
                if rng.random() < 0.75:
                    node = document["nodes"][rng.integers(len(document["nodes"]))]
                    field = _NODE_FIELDS[rng.integers(len(_NODE_FIELDS))]
                    plausible = _PLAUSIBLE[field]
                    node[field] = plausible[rng.integers(len(plausible))] if rng.random() < 0.5 else value
                else:
                    document[_DOCUMENT_FIELDS[rng.integers(len(_DOCUMENT_FIELDS))]] = value

        _edited(path, corrupt)
        out = tmp_path / f"out{case}.glb"
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                retarget(dance, onto=path, out=out)
            except MotionFormatError as err:
                assert str(err).startswith(f"{path}: ") and "\n" not in str(err) and len(str(err)) < 300, str(err)
                assert not out.exists()
                refused += 1
                continue
        assert out.exists()
        danced += 1
    assert danced > 10 and refused > 60, (danced, refused)


def test_bad_character_on_the_command_line(tmp_path, dance, capsys):
    character, _ = _bad(tmp_path, "no skin")
    assert main(["retarget", str(dance.save(tmp_path / "d.npz")), "--onto", str(character), "-o",
                 str(tmp_path / "out.glb")]) == 1
    stderr = capsys.readouterr().err
    assert len(stderr.strip().splitlines()) == 1 and "no skin" in stderr, stderr
    assert not (tmp_path / "out.glb").exists()


def test_retarget_output_must_be_a_character_file(tmp_path, dance):
    with pytest.raises(ConfigError, match=r"\.glb or \.vrm"):
        retarget(dance, onto=make_character(tmp_path / "c.glb", names=MIXAMO), out=tmp_path / "out.bvh")


def test_an_output_under_a_file_is_one_line_before_any_work(tmp_path, dance, capsys):
    """Issue 33 (13): ``-o notes.txt/out.glb`` ended in the OS's bare "File exists"."""
    character = make_character(tmp_path / "c.glb", names=MIXAMO)
    (tmp_path / "notes.txt").write_text("mine")
    args = ["retarget", str(dance.save(tmp_path / "d.npz")), "--onto", str(character), "-o",
            str(tmp_path / "notes.txt" / "out.glb")]
    assert main(args) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [f"danceanyway retarget: error: {tmp_path / 'notes.txt'}: exists and is not a folder"], lines
    assert (tmp_path / "notes.txt").read_text() == "mine"


# ---------------------------------------------------------------------------------------- validator

def test_khronos_validator_reports_no_errors(tmp_path, dance):
    if shutil.which("node") is None or not (NODE_MODULES / "gltf-validator").is_dir():
        pytest.skip(f"needs node and npm gltf-validator in {NODE_MODULES} (.ci/run installs it: npm ci --prefix .ci/node)")
    files = [dance.save(tmp_path / "d.glb"), dance.save(tmp_path / "d.vrma")]
    for kind, spec in CHARACTERS.items():
        files.append(retarget(dance, onto=make_character(tmp_path / f"{kind}.glb", **spec), out=tmp_path / f"{kind}-out.glb"))
    matrices = _as_matrices(make_character(tmp_path / "m.glb", **CHARACTERS["rigify-a-pose"]))  # bones as matrices
    files.append(retarget(dance, onto=matrices, out=tmp_path / "matrices-out.glb"))
    done = subprocess.run(["node", str(JS / "validate_gltf.mjs"), *map(str, files)], capture_output=True, text=True,
                          env={**os.environ, "NODE_PATH": str(NODE_MODULES)}, timeout=120)
    assert done.returncode == 0, done.stderr
    reports = [json.loads(line) for line in done.stdout.splitlines()]
    assert len(reports) == len(files)
    for report in reports:
        assert report["errors"] == 0, report


# ---------------------------------------------------------------------------------------- Blender

def test_blender_imports_one_armature_with_a_skinned_mesh(tmp_path, dance):
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("needs Debian's blender (apt install blender python3-numpy)")
    path = dance.save(tmp_path / "d.glb")
    out = tmp_path / "bones.json"
    done = subprocess.run([blender, "-b", "--factory-startup", "--python", str(REPO / "tests" / "blender" / "glb_bones.py"),
                           "--", str(path), "30", str(out), "0", "45", "89"], capture_output=True, text=True, timeout=300)
    if not out.exists():
        pytest.fail(f"Blender wrote nothing: {done.stdout[-2000:]} {done.stderr[-2000:]}")
    result = json.loads(out.read_text())
    assert result["armatures"] == 1 and result["skinned_meshes"] == 1
    for frame in (0, 45, 89):
        heads = result["frames"][str(frame)]
        got = np.array([heads[name] for name in JOINT_NAMES])
        assert np.abs(got - dance.joints[frame]).max() < 0.01, frame


# ---------------------------------------------------------------------------------------- browsers

@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """A folder served over http with the harness and node_modules, and a headless Chromium."""
    if not (NODE_MODULES / "three").is_dir() or not (NODE_MODULES / "@pixiv" / "three-vrm-animation").is_dir():
        pytest.skip(f"needs npm three and @pixiv/three-vrm(-animation) in {NODE_MODULES} (npm ci --prefix .ci/node)")
    driver = headless_chromium()
    root = tmp_path_factory.mktemp("served")
    for name in ("harness.html", "harness.mjs"):
        shutil.copy(JS / name, root / name)
    (root / "node_modules").symlink_to(NODE_MODULES)
    handler = functools.partial(_QuietHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_address[1]}"
    driver.set_script_timeout(120)
    driver.get(url + "/harness.html")
    for _ in range(100):
        if driver.execute_script("return document.body.dataset.ready") == "1":
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"the harness did not load: {driver.get_log('browser')}")
    yield root, driver
    driver.quit()
    server.shutdown()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, ".mjs": "text/javascript",
                      ".js": "text/javascript", ".glb": "model/gltf-binary", ".vrm": "model/gltf-binary",
                      ".vrma": "model/gltf-binary"}

    def log_message(self, *args) -> None:
        pass


def _call(driver, function: str, *args):
    result = driver.execute_async_script(
        f"const done = arguments[arguments.length - 1];"
        f"window.harness.{function}(...Array.from(arguments).slice(0, -1)).then(done, (e) => done({{error: String(e.stack || e)}}));",
        *args)
    assert "error" not in result, result["error"]
    errors = [entry for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
    assert not errors, errors
    return result


def test_threejs_plays_the_glb(served, dance):
    root, driver = served
    dance.save(root / "d.glb", overwrite=True)
    times = [0, 45, 89]
    result = _call(driver, "playGltf", "/d.glb", "dance", [f / 30 for f in times])
    assert result["skinned"] == 1
    for frame, pose in zip(times, result["frames"]):
        got = np.array([pose[name] for name in JOINT_NAMES])
        assert np.abs(got - dance.joints[frame]).max() < 1e-3, frame


def test_threejs_plays_a_retargeted_mixamo_character(served, dance):
    root, driver = served
    spec = CHARACTERS["mixamo-a-pose-cm"]
    out = retarget(dance, onto=make_character(root / "m.glb", **spec), out=root / "m-out.glb", overwrite=True)
    result = _call(driver, "playGltf", "/" + out.name, "danceanyway", [45 / 30])
    # three.js sanitises node names (":" is reserved in its track paths).
    pose = {name.replace("mixamorig", "").lstrip(":_"): p for name, p in result["frames"][0].items()}
    for j in range(1, 24):
        child, parent = SMPL[j], SMPL[PARENT[j]]
        if child in BRANCH or child not in MIXAMO or parent not in MIXAMO:
            continue
        a = np.array(pose[MIXAMO[child]]) - np.array(pose[MIXAMO[parent]])
        assert _angle(a, dance.joints[45, j] - dance.joints[45, PARENT[j]]) < 2.0, child


def test_a_vrm_avatar_dances_the_vrma(served, dance):
    root, driver = served
    # A VRM 1.0 avatar as the specification normalises it: a T-pose with no rest rotations.
    make_character(root / "avatar.vrm", names=VRM, vrm=True, body=TPOSE_BODY, bone_axes=False)
    dance.save(root / "d.vrma", overwrite=True)
    times = [0, 45, 89]
    result = _call(driver, "playVrm", "/avatar.vrm", "/d.vrma", [f / 30 for f in times])
    assert "hips" in result["bones"] and "leftUpperArm" in result["bones"]
    # The player scales the hips' path by the avatar's hips height over the file's.
    avatar_hips = rest_world()[0, 1]
    from danceanyway.motion.formats.glb import standing_height
    scale = avatar_hips / standing_height()
    joint_of = {bone: SMPL.index(joint) for joint, bone in VRM.items()}
    for frame, pose in zip(times, result["frames"]):
        hips = np.array(pose["hips"])
        assert np.linalg.norm(hips - dance.joints[frame, 0] * scale) < 0.02, frame
        for bone, j in joint_of.items():
            if SMPL[j] in BRANCH or bone == "hips":
                continue
            parent = SMPL.index(SMPL[PARENT[j]])
            parent_bone = VRM[SMPL[parent]]
            a = np.array(pose[bone]) - np.array(pose[parent_bone])
            b = dance.joints[frame, j] - dance.joints[frame, parent]
            assert _angle(a, b) < 3.0, (frame, bone)


def test_the_viewer_shows_the_mannequin(served, tmp_path, dance):
    _, driver = served
    page = tmp_path / "v.html"
    assert main(["view", str(dance.save(tmp_path / "d.glb")), "--figure", "mannequin", "-o", str(page), "--quiet"]) == 0
    driver.get(page.as_uri())
    for _ in range(100):
        if driver.execute_script("return document.body.dataset.ready") == "1":
            break
        time.sleep(0.1)
    assert driver.execute_script("return window.danceViewer.figure") == "mannequin"
    for frame in (0, 45, 89):
        driver.execute_script(f"window.danceViewer.seek({frame / 30})")
        pose = np.array(driver.execute_script("return window.danceViewer.pose(0)"))
        assert np.abs(pose - dance.joints[frame]).max() < 1e-3, frame
    assert not [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def test_quaternion_signs_are_continuous():
    from danceanyway.motion.gltf import continuous_quaternions

    rng = np.random.default_rng(1)
    q = rng.normal(size=(200, 3, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    out = continuous_quaternions(q)
    assert (np.sum(out[1:] * out[:-1], axis=-1) >= 0).all()
    assert np.allclose(np.abs(np.sum(out * q, axis=-1)), 1)  # each frame is the same rotation


def test_writer_options_are_checked(tmp_path, dance):
    from danceanyway.motion import write_motion

    with pytest.raises(ConfigError, match="unknown writer option"):
        write_motion(tmp_path / "e.npz", dance, colour="red")
    assert not (tmp_path / "e.npz").exists()
    with pytest.raises(ConfigError, match="figure"):
        dance.save(tmp_path / "d.html", figure="robot")
    assert not (tmp_path / "d.html").exists()
