"""Run by Blender: import a .glb with Blender's own glTF importer and print its armature.

    blender -b --factory-startup --python tests/blender/glb_bones.py -- DANCE.glb FPS OUT.json F1 F2 ...

Writes {"armatures": n, "skinned_meshes": n, "frames": {F: {bone: [x, y, z]}}}: the bones' head
positions in world space at the scene frames F, at a scene frame rate of FPS (set before the
import, so Blender keys the animation at its own frames), in glTF's axes (y up).
"""

import json
import sys

import numpy

numpy.bool = bool  # Debian's Blender 3.4 glTF importer still uses the removed alias

import bpy  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:]
path, fps, out, frames = argv[0], int(argv[1]), argv[2], [int(f) for f in argv[3:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = fps, 1.0
bpy.ops.import_scene.gltf(filepath=path)
armatures = [o for o in scene.objects if o.type == "ARMATURE"]
skinned = [o for o in scene.objects if o.type == "MESH" and any(m.type == "ARMATURE" for m in o.modifiers)]
result = {"armatures": len(armatures), "skinned_meshes": len(skinned), "frames": {}}
for frame in frames:
    scene.frame_set(frame)
    heads = {}
    for arm in armatures:
        for bone in arm.pose.bones:
            x, y, z = arm.matrix_world @ bone.head
            heads[bone.name] = [x, z, -y]  # Blender's z up -> glTF's y up
    result["frames"][str(frame)] = heads
with open(out, "w") as fh:
    json.dump(result, fh)
