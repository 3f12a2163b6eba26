"""Run by Blender: import a dancing .glb with Blender's own glTF importer and measure its feet.

    blender -b --factory-startup --python tests/blender/lowest_vertex.py -- DANCE.glb FPS OUT.json [ANIMATION]

Writes {"frames": n, "lowest": [...]}: the lowest vertex height (metres, Blender's z up) of the
skinned meshes as Blender deforms them, at every scene frame of the animation, at a scene frame
rate of FPS (set before the import, so Blender keys the animation at its own frames).
"""

import json
import sys

import numpy

numpy.bool = bool  # Debian's Blender 3.4 glTF importer still uses the removed alias

import bpy  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:]
path, fps, out = argv[0], int(argv[1]), argv[2]
animation = argv[3] if len(argv) > 3 else None
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = fps, 1.0
bpy.ops.import_scene.gltf(filepath=path)
armatures = [o for o in scene.objects if o.type == "ARMATURE"]
actions = [a for a in bpy.data.actions if animation is None or a.name.startswith(animation)]
for arm in armatures:
    if actions:
        arm.animation_data_create()
        arm.animation_data.action = actions[0]
first, last = (int(v) for v in actions[0].frame_range) if actions else (0, 0)
meshes = [o for o in scene.objects if o.type == "MESH"]
lowest = []
for frame in range(first, last + 1):
    scene.frame_set(frame)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    low = min(min((o.matrix_world @ v.co).z for v in o.evaluated_get(depsgraph).data.vertices) for o in meshes)
    lowest.append(low)
with open(out, "w") as fh:
    json.dump({"frames": len(lowest), "lowest": lowest}, fh)
