"""The IES matched scene (tests/addon/test_ies_cycles.py): a white Lambert
floor (albedo 0.8) seen straight down by an orthographic camera (6 m
across, 48 x 48 px, pixel (i, j) centre at x = (i + 0.5) / 8 - 3,
y = 3 - (j + 0.5) / 8), lit by one point light (100 W, radius 0, 2 m up,
turned by Euler XYZ (0.4, 0.2, 0.7) rad) whose Emission Strength is an
IES Texture's Fac, from tests/data/ies/asymmetric_spot.ies ("external")
or the same text in a Blender text block ("internal"); "spot": the same
with a spot light instead (cone 120 deg, blend 0.15, the file's profile).
"""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))

import matched_scenes  # noqa: E402

NAMES = ("external", "internal", "spot")
SIZE = 48
ORTHO = 6.0
IES_FILE = os.path.join(HERE, "ies", "asymmetric_spot.ies")
LIGHT_LOCATION = (0.3, -0.2, 2.0)
LIGHT_ROTATION = (0.4, 0.2, 0.7)
POWER = 100.0
ALBEDO = 0.8
SPOT_SIZE = 2.0943951023931953   # 120 deg
SPOT_BLEND = 0.15


def pixel_points():
    """(SIZE, SIZE, 3) the floor point at each pixel centre (row 0 at the top)."""
    import numpy as np
    c = (np.arange(SIZE) + 0.5) / SIZE * ORTHO - ORTHO / 2
    x, y = np.meshgrid(c, -c)
    return np.stack([x, y, np.zeros_like(x)], -1)


def build(name: str = "external"):
    if name not in NAMES:
        raise ValueError(f"name: expected one of {NAMES}, got {name!r}")
    scene = matched_scenes._empty_black_scene(SIZE, SIZE)
    floor = matched_scenes._diffuse_material("Floor", (ALBEDO,) * 3)
    s = 5.0
    matched_scenes._mesh_object(scene, "Floor", [(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)],
                                [(0, 1, 2, 3)], floor)
    cam = bpy.data.cameras.new("Camera")
    cam.type = "ORTHO"
    cam.ortho_scale = ORTHO
    cam.clip_start = 0.05
    cam.clip_end = 100.0
    cam_ob = bpy.data.objects.new("Camera", cam)
    cam_ob.location = (0.0, 0.0, 10.0)
    scene.collection.objects.link(cam_ob)
    scene.camera = cam_ob
    if name == "spot":
        ob = matched_scenes._light(scene, "SpotIES", "SPOT", LIGHT_LOCATION, POWER, shadow_soft_size=0.0,
                                   spot_size=SPOT_SIZE, spot_blend=SPOT_BLEND)
    else:
        ob = matched_scenes._light(scene, "PointIES", "POINT", LIGHT_LOCATION, POWER, shadow_soft_size=0.0)
    ob.rotation_euler = LIGHT_ROTATION
    light = ob.data
    light.use_nodes = True
    tree = light.node_tree
    em = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission")
    tex = tree.nodes.new("ShaderNodeTexIES")
    tex.name = "Profile"
    if name != "internal":
        tex.mode = "EXTERNAL"
        tex.filepath = IES_FILE
    else:
        tex.mode = "INTERNAL"
        text = bpy.data.texts.new("asymmetric_spot.ies")
        with open(IES_FILE) as f:
            text.from_string(f.read())
        tex.ies = text
    tree.links.new(tex.outputs["Fac"], em.inputs["Strength"])
    bpy.context.view_layer.update()
    return scene
