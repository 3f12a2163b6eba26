"""Run by Blender: render one frame of a dancing .glb (its glTF importer, Cycles on the CPU).

    blender -b --factory-startup --python scripts/blender_render.py -- DANCE.glb OUT.png FRAME [ANIMATION]

The scene: the imported character, a floor, a sun and a sky light, a camera framing the figure.
"""

import sys

import numpy

numpy.bool = bool  # Debian's Blender 3.4 glTF importer still uses the removed alias

import bpy
from mathutils import Vector

argv = sys.argv[sys.argv.index("--") + 1:]
path, out, frame = argv[0], argv[1], int(argv[2])
animation = argv[3] if len(argv) > 3 else None
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = 30
bpy.ops.import_scene.gltf(filepath=path)
for obj in scene.objects:
    if obj.type == "ARMATURE" and animation and animation in bpy.data.actions:
        obj.animation_data_create()
        obj.animation_data.action = bpy.data.actions[animation]
scene.frame_set(frame)
meshes = [o for o in scene.objects if o.type == "MESH"]
depsgraph = bpy.context.evaluated_depsgraph_get()
points = [o.evaluated_get(depsgraph).matrix_world @ v.co for o in meshes for v in o.evaluated_get(depsgraph).data.vertices]
low = Vector((min(p.x for p in points), min(p.y for p in points), min(p.z for p in points)))
high = Vector((max(p.x for p in points), max(p.y for p in points), max(p.z for p in points)))
centre = (low + high) / 2
bpy.ops.mesh.primitive_plane_add(size=30, location=(centre.x, centre.y, low.z))
floor = bpy.context.active_object
floor.data.materials.append(bpy.data.materials.new("floor"))
floor.data.materials[0].diffuse_color = (0.85, 0.82, 0.76, 1)
bpy.ops.object.light_add(type="SUN", location=(3, -3, 6))
bpy.context.active_object.data.energy = 3.0
bpy.context.active_object.rotation_euler = (0.7, 0.2, 0.6)
height = high.z - low.z
bpy.ops.object.camera_add(location=(centre.x + 0.7 * height, centre.y - 1.6 * height, centre.z + 0.25 * height))
camera = bpy.context.active_object
direction = centre - camera.location
camera.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
scene.camera = camera
world = bpy.data.worlds.new("sky")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs[0].default_value = (0.95, 0.94, 0.92, 1)
world.node_tree.nodes["Background"].inputs[1].default_value = 0.8
scene.world = world
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 48
scene.cycles.use_denoising = False  # Debian builds Blender without OpenImageDenoise
scene.render.resolution_x, scene.render.resolution_y = 640, 640
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
