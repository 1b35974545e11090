"""The matched scene of the pass tests (tests/addon/test_aov_passes.py):
the point-light scene of tests/addon/matched_scenes.py plus a smooth
UV-mapped sphere, object and material pass indices and mist settings, with
every data pass of Cycles switched on. ``build_pass_scene()`` resets bpy.
"""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import matched_scenes  # noqa: E402
from tools.bench.cycles_reference import diffuse_material  # noqa: E402

# Blender view-layer toggles of the data passes
PASS_TOGGLES = ("use_pass_z", "use_pass_mist", "use_pass_normal", "use_pass_position", "use_pass_uv",
                "use_pass_object_index", "use_pass_material_index", "use_pass_cryptomatte_object",
                "use_pass_cryptomatte_material")
OBJECT_INDEX = {"Floor": 1, "BoxA": 2, "BoxB": 3, "Sphere": 7}
MATERIAL_INDEX = {"Floor": 4, "BoxA": 5, "BoxB": 0, "SphereMat": 9}
MIST = dict(start=3.0, depth=5.0, falloff="QUADRATIC")


def build_pass_scene(camera="PERSP"):
    scene = matched_scenes.build_scene("point")
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.45, location=(0.15, -1.1, 0.45), segments=16, ring_count=8)
    sphere = bpy.context.active_object
    sphere.name = "Sphere"
    for poly in sphere.data.polygons:
        poly.use_smooth = True
    sphere.data.materials.append(diffuse_material("SphereMat", (0.7, 0.7, 0.3)))
    for name, index in OBJECT_INDEX.items():
        bpy.data.objects[name].pass_index = index
    for name, index in MATERIAL_INDEX.items():
        bpy.data.materials[name].pass_index = index
    mist = scene.world.mist_settings
    mist.start, mist.depth, mist.falloff = MIST["start"], MIST["depth"], MIST["falloff"]
    if camera == "ORTHO":
        cam = scene.camera.data
        cam.type = "ORTHO"
        cam.ortho_scale = 6.0
    layer = bpy.context.view_layer
    for toggle in PASS_TOGGLES:
        setattr(layer, toggle, True)
    layer.cycles.denoising_store_passes = True
    bpy.context.view_layer.update()
    return scene
