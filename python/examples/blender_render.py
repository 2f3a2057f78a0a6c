"""Renders a Pyroclast bake in Blender (Cycles), placed as in scenes/demo.toml.

    build/pyroclast bake scenes/demo.toml -o out/demo.vdb
    blender -b -P python/examples/blender_render.py -- out/demo.vdb out/demo_blender.png

or with the `bpy` wheel from PyPI (Blender 4.2 for Python 3.11): python blender_render.py IN.vdb OUT.png.
Pyroclast is y-up, Blender z-up: points map as (x, y, z) -> (x, -z, y), and the volume object is
turned 90 degrees about x to match.
"""
import math, sys
import bpy
from mathutils import Vector

vdb, out = sys.argv[-2], sys.argv[-1]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
bpy.ops.object.volume_import(filepath=vdb)
obj = bpy.context.selected_objects[0]

mat = bpy.data.materials.new("puffs")
mat.use_nodes = True
nodes = mat.node_tree.nodes
nodes.clear()
volume = nodes.new("ShaderNodeVolumePrincipled")
volume.inputs["Density"].default_value = 1.0
volume.inputs["Density Attribute"].default_value = "density"
volume.inputs["Color Attribute"].default_value = "color"
output = nodes.new("ShaderNodeOutputMaterial")
mat.node_tree.links.new(volume.outputs["Volume"], output.inputs["Volume"])
obj.data.materials.append(mat)

# The demo's camera: at (0, 0.6, 8) looking at (0, 0.3, 0), y up (Blender is z up: swap).
def b(v):
    return Vector((v[0], -v[2], v[1]))
cam_data = bpy.data.cameras.new("cam")
cam_data.sensor_fit = "VERTICAL"
cam_data.angle = math.radians(40)
cam = bpy.data.objects.new("cam", cam_data)
scene.collection.objects.link(cam)
cam.location = b((0, 0.6, 8))
cam.rotation_euler = (b((0, 0.3, 0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
scene.camera = cam
# Blender's volume objects live in z-up space: rotate the grid from y-up into it.
obj.rotation_euler = (math.radians(90), 0, 0)

for pos, color, power in (((6, 7, 5), (1.0, 0.85, 0.65), 20000), ((-6, 2, 4), (0.35, 0.45, 0.7), 6000)):
    light_data = bpy.data.lights.new("l", "POINT")
    light_data.color = color
    light_data.energy = power
    light = bpy.data.objects.new("l", light_data)
    light.location = b(pos)
    scene.collection.objects.link(light)

world = bpy.data.worlds.new("w")
world.color = (0.015, 0.02, 0.035)
scene.world = world
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 48
scene.cycles.volume_step_rate = 1.0
scene.cycles.volume_bounces = 0
scene.render.resolution_x, scene.render.resolution_y = 640, 360
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
