"""docs/retarget_character.png: the bundled model's dance retargeted onto a Mixamo-named character,
rendered by Blender (its own glTF importer, Cycles on the CPU).

The character is made here as a user's rig would come: Mixamo bone names (``mixamorig:Hips``
...), an A-pose, other proportions than SMPL's (longer legs and arms, a narrower pelvis), bone
axes along the bones, an armature at scale 0.01 (centimetres) and finger bones no scheme maps;
its skin is the package's mannequin built on that skeleton. Needs Debian's blender and
python3-numpy. Usage::

    .venv/bin/python scripts/character_screenshot.py [--at 6] [--out docs/retarget_character.png]
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from danceanyway import generate, retarget
from danceanyway.model_file import BUNDLED_SONG
from danceanyway.motion.formats.glb import add_skinned_mesh
from danceanyway.motion.gltf import BufferBuilder, pack_glb
from danceanyway.motion.mannequin import figure_on

from danceanyway.skeleton import JOINT_NAMES, PARENTS, REST_OFFSETS, matrix_to_quat, rotation_between

MIXAMO = {"pelvis": "Hips", "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2", "neck": "Neck", "head": "Head",
          "collar": "Shoulder", "shoulder": "Arm", "elbow": "ForeArm", "wrist": "Hand", "hand": "HandMiddle1",
          "hip": "UpLeg", "knee": "Leg", "ankle": "Foot", "foot": "ToeBase"}
SCALE = {"knee": 1.12, "ankle": 1.12, "shoulder": 1.0, "elbow": 1.08, "wrist": 1.08, "hip": 0.85}
RENDER = Path(__file__).with_name("blender_render.py")


def mixamo_name(joint: str) -> str:
    side, _, base = joint.partition("_")
    if side in ("left", "right"):
        return "mixamorig:" + side.capitalize() + MIXAMO[base]
    return "mixamorig:" + MIXAMO[joint]


def a_pose_rest() -> np.ndarray:
    """World joint positions of the character at rest: SMPL scaled per bone, arms 45 deg down."""
    offsets = np.array(REST_OFFSETS)
    for j, name in enumerate(JOINT_NAMES):
        offsets[j] *= SCALE.get(name.partition("_")[2] or name, 1.0)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        angle = -sign * np.radians(45)
        turn = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
        for part in ("elbow", "wrist", "hand"):
            j = JOINT_NAMES.index(f"{side}_{part}")
            offsets[j] = turn @ offsets[j]
    pos = np.zeros((24, 3))
    pos[0] = (0, 1.0, 0)
    for j in range(1, 24):
        pos[j] = pos[PARENTS[j]] + offsets[j]
    return pos


def character_glb(path: Path) -> Path:
    """The character (module docstring) as a .glb."""
    rest = a_pose_rest()
    children = {j: [c for c in range(24) if PARENTS[c] == j] for j in range(24)}
    world = np.tile(np.eye(4), (25, 1, 1))  # node 0: the armature, at 0.01
    world[0, :3, :3] *= 0.01
    for j in range(24):
        aim = rest[children[j][0]] - rest[j] if children[j] and j != 0 else (rest[j] - rest[PARENTS[j]] if j else (0, 1, 0))
        world[j + 1, :3, :3] = rotation_between(np.array([0.0, 1.0, 0.0]), np.asarray(aim, dtype=float)) * 0.01
        world[j + 1, :3, 3] = rest[j]
    nodes = [{"name": "Armature", "scale": [0.01] * 3, "children": [1]}]
    for j in range(24):
        parent = 0 if j == 0 else PARENTS[j] + 1
        local = np.linalg.inv(world[parent]) @ world[j + 1]
        x, y, z = local[:3, 3]
        w, qx, qy, qz = matrix_to_quat(local[:3, :3] / np.linalg.norm(local[:3, 0]))
        nodes.append({"name": mixamo_name(JOINT_NAMES[j]), "translation": [float(x), float(y), float(z)],
                      "rotation": [float(qx), float(qy), float(qz), float(w)],
                      **({"children": [c + 1 for c in children[j]]} if children[j] else {})})
    nodes.append({"name": "Body", "mesh": 0, "skin": 0})
    document = {"asset": {"version": "2.0", "generator": "danceanyway scripts/character_screenshot.py"},
                "scene": 0, "scenes": [{"nodes": [0, 25]}], "nodes": nodes}
    builder = BufferBuilder(document)
    add_skinned_mesh(document, builder, figure_on(rest), joints=list(range(1, 25)),
                     inverse_bind=np.linalg.inv(world[1:]), name="Body", colour=(0.36, 0.55, 0.78, 1.0))
    path.write_bytes(pack_glb(document, builder.binary()))
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--at", type=float, default=6.0, help="time of the picture, seconds")
    parser.add_argument("--out", default="docs/retarget_character.png")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        character = character_glb(tmp / "character.glb")
        dance = generate(BUNDLED_SONG, end=args.at + 1, fps=30, seed=0)
        out = retarget(dance, onto=character, out=tmp / "dancing.glb")
        subprocess.run(["blender", "-b", "--factory-startup", "--python", str(RENDER), "--", str(out),
                        str(Path(args.out).resolve()), str(int(round(args.at * 30))), "danceanyway"],
                       check=True)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
