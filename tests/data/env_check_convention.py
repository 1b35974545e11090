"""Verify Blender's equirectangular convention and the Mapping node's rotation
against Cycles (run by hand; ~5 s per mode):

    .venv/bin/python tests/data/env_check_convention.py [none|POINT:Generated|TEXTURE:Generated|...]

An Environment Texture (Closest interpolation) of a 64 x 32 float image whose
texel (column i, Blender row j from the bottom) holds R = (i + .5)/64,
G = (j + .5)/32 is rendered as the background by Cycles (1 sample,
pixel-centre filter) through a 100 deg perspective camera in five
orientations. For every pixel the camera ray direction d (world), mapped by
the Mapping node (lookup = R(euler XYZ) @ d for POINT/VECTOR/NORMAL,
R^T @ d for TEXTURE), is converted with lightcuts_core.envmap.direction_to_uv
(u = 0.5 - atan2(y, x)/2pi, v = 0.5 + atan2(z, hypot(x, y))/pi) and the
texel it predicts must be the one Cycles shows. Prints the fraction of
matching pixels per orientation (measured: 1.0 everywhere for none,
POINT/TEXTURE/VECTOR/NORMAL from Generated, POINT from Object).
"""
import math
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tests", "addon"))
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

import bpy  # noqa: E402
import OpenImageIO as oiio  # noqa: E402
from mathutils import Euler  # noqa: E402

import check_units  # noqa: E402
import matched_scenes  # noqa: E402
from lightcuts_core.envmap import direction_to_uv  # noqa: E402

W, H = 64, 32
EULER = (math.radians(30), math.radians(-50), math.radians(70))


def check(mode="none"):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 40, 30
    scene.render.resolution_percentage = 100
    world = bpy.data.worlds.new("W")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    nt = world.node_tree
    bg = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs["Strength"].default_value = 1.0
    img = bpy.data.images.new("uv", W, H, float_buffer=True)
    jj, ii = np.meshgrid(np.arange(W), np.arange(H))
    px = np.stack([(jj + 0.5) / W, (ii + 0.5) / H, np.zeros(jj.shape), np.ones(jj.shape)], -1)
    img.pixels.foreach_set(px.astype(np.float32).ravel())
    img.pack()
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = img
    env.interpolation = "Closest"
    nt.links.new(env.outputs["Color"], bg.inputs["Color"])
    lookup = np.eye(3)
    if mode != "none":
        vector_type, socket = mode.split(":")
        tc = nt.nodes.new("ShaderNodeTexCoord")
        mp = nt.nodes.new("ShaderNodeMapping")
        mp.vector_type = vector_type
        mp.inputs["Rotation"].default_value = EULER
        nt.links.new(tc.outputs[socket], mp.inputs["Vector"])
        nt.links.new(mp.outputs["Vector"], env.inputs["Vector"])
        rot = np.array(Euler(EULER, "XYZ").to_matrix())
        lookup = rot.T if vector_type == "TEXTURE" else rot
    cam = bpy.data.cameras.new("C")
    cam.angle = math.radians(100)
    co = bpy.data.objects.new("C", cam)
    scene.collection.objects.link(co)
    scene.camera = co
    matched_scenes.cycles_settings(scene, 1, 1)
    fractions = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, rot in enumerate([(90, 0, 0), (90, 0, 90), (90, 0, 200), (20, 0, 0), (160, 0, 45)]):
            co.rotation_euler = tuple(math.radians(a) for a in rot)
            bpy.context.view_layer.update()
            scene.render.filepath = os.path.join(tmp, f"c{k}.exr")
            bpy.ops.render.render(write_still=True)
            got = np.asarray(oiio.ImageBuf(scene.render.filepath).get_pixels(oiio.FLOAT))[..., :3].reshape(-1, 3)
            _, d = check_units.camera_rays(scene)
            u, v = direction_to_uv(d @ lookup.T)
            pu = (np.floor(u * W) + 0.5) / W
            pv = (np.floor(v * H) + 0.5) / H
            du = np.abs(got[:, 0] - pu)
            du = np.minimum(du, 1 - du)
            fractions.append(float(((du < 1e-4) & (np.abs(got[:, 1] - pv) < 1e-4)).mean()))
    return fractions


if __name__ == "__main__":
    for m in sys.argv[1:] or ["none", "POINT:Generated", "TEXTURE:Generated"]:
        print(m, "fraction of pixels matching:", check(m), flush=True)
