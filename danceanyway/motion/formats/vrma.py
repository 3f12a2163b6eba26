"""VRM Animation (.vrma): the dance for any VRM 1.0 avatar (the ``VRMC_vrm_animation`` extension).

A ``.vrma`` is a glTF binary with no mesh: a skeleton, one animation and the extension that
names which node is which VRM humanoid bone. What this package writes:

- the SMPL-24 joints as nodes (named as in the BVH), in VRM's rest pose, the T-pose
  (:func:`~danceanyway.motion.retarget.tpose_offsets`: spine up, legs down, arms along x), the
  hips at their standing height; VRM players read the rest pose from the file and expect it
  to be the T-pose;
- the dance retargeted onto that T-pose (:mod:`~danceanyway.motion.retarget`), so each humanoid
  bone points where the dancer's bone points: local rotations of every joint and the hips'
  translation, keyed at every output frame;
- ``humanoid.humanBones`` for the 22 SMPL joints that have a VRM bone
  (:data:`~danceanyway.motion.retarget.VRM_BONES`; SMPL's palm end has none).

A player scales the hips' path by the avatar's hips height over this file's (that is what
``@pixiv/three-vrm-animation`` does), so any avatar dances in place of the dancer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS, rest_positions
from ..core import Exportable
from ..gltf import BufferBuilder, pack_glb
from ..retarget import VRM_BONES, Rig, retarget, tpose_offsets
from . import MotionFormat
from .glb import add_skeleton_animation, dance_document, skeleton_nodes, standing_height

EXTENSION = "VRMC_vrm_animation"
SPEC_VERSION = "1.0"


def tpose_rig() -> Rig:
    """The file's own skeleton: SMPL-24 in the T-pose, hips at standing height, SMPL order."""
    world = np.tile(np.eye(4), (NUM_JOINTS, 1, 1))
    world[:, :3, 3] = rest_positions(tpose_offsets()) + [0.0, standing_height(), 0.0]
    return Rig(parents=tuple(PARENTS), rest_world=world, joints={j: j for j in range(NUM_JOINTS)})


def vrma_bytes(dance: Exportable) -> bytes:
    """The ``.vrma`` of a dance (the module docstring)."""
    rig = tpose_rig()
    document = dance_document(dance)
    document.update({
        "extensionsUsed": [EXTENSION],
        "extensions": {EXTENSION: {"specVersion": SPEC_VERSION, "humanoid": {"humanBones": {
            bone: {"node": JOINT_INDEX[joint]} for joint, bone in VRM_BONES.items()}}}},
        "scenes": [{"name": "danceanyway", "nodes": [0]}],
    })
    nodes = skeleton_nodes(tpose_offsets())
    nodes[0]["translation"] = [float(v) for v in rig.rest_world[0, :3, 3]]
    document["nodes"] = nodes
    builder = BufferBuilder(document)
    local, hips = retarget(rig, dance.rotations, dance.joints[:, 0])
    add_skeleton_animation(document, builder, fps=dance.fps, pelvis=hips,
                           rotations=np.stack([local[j] for j in range(NUM_JOINTS)], axis=1))
    return pack_glb(document, builder.binary())


def write(path: Path, dance: Exportable) -> None:
    """A dance as ``.vrma`` at its output rate, written directly (``write_motions`` makes it atomic)."""
    path.write_bytes(vrma_bytes(dance))


FORMAT = MotionFormat(name="vrma", suffixes=(".vrma",), read=None, write=write,
                      describe="a .vrma VRM Animation (written only)")
