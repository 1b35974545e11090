"""Build blend_scenes/interior.blend: a textured living room for issue 13.

    .venv/bin/python blend_scenes/make_interior.py [--out FILE]

Every texture is made here with numpy (no external asset; nothing to
credit but this script) and packed into the file:

- a wood floor (planks with grain, sRGB image, UV-mapped in metres through a
  Mapping node) with a ridged normal map;
- a tiled wall (tiles and grout, sRGB image, Repeat) bump-mapped by its
  grout (Bump node on a Non-Color height image);
- a glass door (Glass BSDF pane in a frame), a mirror (Principled metallic
  1, roughness 0.02), a TV screen (an emission image: the picture glows);
- a rug whose colour is a Noise Texture through a Color Ramp (evaluated
  per hit since session 16, lightcuts_core/noise.py; baked through Cycles
  by the add-on before, at each background render: the bake was never
  saved into interior.blend, which packs only the five images below), a
  sofa and a table (Principled, the table top textured), a
  painted colour attribute on a vase;
- 2,304 lights: a ceiling of 48 x 48 small point lamps in 4 recessed
  panels, plus the TV's emission;
- 640 x 480, engine LIGHTCUTS when the add-on can be registered (else the
  file keeps Cycles and records "LIGHTCUTS" in scene["lightcuts_engine"]).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile

import bpy
import numpy as np
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))


def register_engine():
    try:
        import lightcuts_addon
        lightcuts_addon.register()
    except Exception as exc:  # noqa: BLE001
        print(f"make_interior: Lightcuts add-on not registered ({exc}); keeping Cycles")
        return False
    return True


def image(name, px, float_file=False, colorspace="sRGB"):
    """A packed image of pixels px (H,W,4), row 0 at the bottom."""
    h, w = px.shape[:2]
    tmp = bpy.data.images.new(name + "_tmp", w, h, alpha=False, float_buffer=float_file)
    tmp.pixels.foreach_set(np.ascontiguousarray(np.clip(px, 0, None), np.float32).ravel())
    path = os.path.join(tempfile.mkdtemp(prefix="lc-interior-"), name + (".exr" if float_file else ".png"))
    tmp.filepath_raw = path
    tmp.file_format = "OPEN_EXR" if float_file else "PNG"
    tmp.save()
    bpy.data.images.remove(tmp)
    img = bpy.data.images.load(path)
    img.name = name
    img.colorspace_settings.name = colorspace
    img.pack()
    return img


def wood_pixels(n=512, seed=3):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n] / n
    plank = np.floor(y * 8)                                   # 8 planks across
    offset = rng.uniform(0, 1, 8)[plank.astype(int)]
    grain = 0.5 + 0.5 * np.sin((x + offset) * 60 + 4 * np.sin(y * 30 + offset * 9))
    tone = rng.uniform(0.8, 1.2, 8)[plank.astype(int)]
    seam = (np.abs((y * 8) % 1 - 0.5) > 0.48) | (np.abs(((x + offset) * 2) % 1 - 0.5) > 0.495)
    px = np.ones((n, n, 4), np.float32)
    px[..., 0] = (0.45 + 0.2 * grain) * tone
    px[..., 1] = (0.28 + 0.12 * grain) * tone
    px[..., 2] = (0.15 + 0.06 * grain) * tone
    px[seam, :3] *= 0.35
    return np.clip(px, 0, 1)


def wood_normal_pixels(n=256):
    y = (np.arange(n) + 0.5) / n
    slope = 0.25 * np.sin(2 * math.pi * 8 * y)
    nrm = np.stack([np.zeros(n), -slope, np.ones(n)], 1)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    px = np.ones((n, n, 4), np.float32)
    px[..., :3] = (0.5 + 0.5 * nrm)[:, None, :]
    return px


def tile_pixels(n=256):
    y, x = np.mgrid[0:n, 0:n] / n
    grout = (np.abs(x - 0.5) > 0.47) | (np.abs(y - 0.5) > 0.47)
    px = np.ones((n, n, 4), np.float32)
    px[..., :3] = (0.82, 0.86, 0.88)
    px[grout, :3] = (0.35, 0.33, 0.3)
    height = np.ones((n, n, 4), np.float32)
    height[..., :3] = np.where(grout, 0.0, 1.0)[..., None]
    return px, height


def tv_pixels(w=320, h=180):
    y, x = np.mgrid[0:h, 0:w]
    px = np.ones((h, w, 4), np.float32)
    px[..., 0] = 0.5 + 0.5 * np.sin(x / w * 6.0)
    px[..., 1] = 0.5 + 0.5 * np.sin(y / h * 5.0 + 1.0)
    px[..., 2] = 0.6 + 0.4 * np.cos((x + y) / w * 4.0)
    return px


def box(name, lo, hi, material, uv_scale=1.0):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
         (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    return mesh(name, v, f, material, uv_scale)


def mesh(name, verts, faces, material, uv_scale=1.0, flip=False, uv_offset=(0.0, 0.0)):
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], [tuple(reversed(q)) for q in faces] if flip else faces)
    me.validate()
    uv = me.uv_layers.new(name="UVMap")
    cv = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", cv)
    co = np.array(verts, np.float64)[cv]
    # planar UVs in metres along the face's two other axes
    fn = np.zeros((len(me.loops), 3))
    for poly in me.polygons:
        fn[poly.loop_start:poly.loop_start + poly.loop_total] = np.abs(poly.normal)
    axis = np.argmax(fn, axis=1)
    keep = np.array([[1, 2], [0, 2], [0, 1]])[axis]
    uvs = np.take_along_axis(co, keep, axis=1) * np.asarray(uv_scale) + np.asarray(uv_offset)
    uv.uv.foreach_set("vector", uvs.astype(np.float32).ravel())
    me.materials.append(material)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def node_material(name):
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    bsdf = nt.nodes.get("Principled BSDF")
    return mat, nt, bsdf


def build(out_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    world = bpy.data.worlds.new("World")
    scene.world = world
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs["Color"].default_value = (0.02, 0.025, 0.03, 1.0)
    bg.inputs["Strength"].default_value = 1.0

    # floor: wood + normal map
    floor, nt, bsdf = node_material("WoodFloor")
    wood = nt.nodes.new("ShaderNodeTexImage")
    wood.image = image("wood", wood_pixels())
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (0.4, 0.4, 1.0)
    coords = nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], wood.inputs["Vector"])
    nt.links.new(wood.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.35
    wn = nt.nodes.new("ShaderNodeTexImage")
    wn.image = image("wood_normal", wood_normal_pixels(), True, "Non-Color")
    nt.links.new(mapping.outputs["Vector"], wn.inputs["Vector"])
    nmap = nt.nodes.new("ShaderNodeNormalMap")
    nt.links.new(wn.outputs["Color"], nmap.inputs["Color"])
    nt.links.new(nmap.outputs["Normal"], bsdf.inputs["Normal"])

    # tiled wall + bump
    tiles, nt, bsdf = node_material("TiledWall")
    tpx, hpx = tile_pixels()
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = image("tiles", tpx)
    coords = nt.nodes.new("ShaderNodeTexCoord")
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (3.0, 3.0, 1.0)
    nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    nt.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    htex = nt.nodes.new("ShaderNodeTexImage")
    htex.image = image("tile_height", hpx, True, "Non-Color")
    nt.links.new(mapping.outputs["Vector"], htex.inputs["Vector"])
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value = 0.003
    nt.links.new(htex.outputs["Color"], bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    bsdf.inputs["Roughness"].default_value = 0.25

    plaster, _, b = node_material("Plaster")
    b.inputs["Base Color"].default_value = (0.75, 0.72, 0.66, 1.0)
    b.inputs["Roughness"].default_value = 0.9

    glass, nt, _ = node_material("DoorGlass")
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    g = nt.nodes.new("ShaderNodeBsdfGlass")
    g.inputs["IOR"].default_value = 1.5
    g.inputs["Roughness"].default_value = 0.0
    nt.links.new(g.outputs[0], nt.nodes["Material Output"].inputs["Surface"])

    mirror, _, b = node_material("Mirror")
    b.inputs["Metallic"].default_value = 1.0
    b.inputs["Roughness"].default_value = 0.02
    b.inputs["Base Color"].default_value = (0.95, 0.95, 0.95, 1.0)

    screen, nt, b = node_material("TVScreen")
    tv = nt.nodes.new("ShaderNodeTexImage")
    tv.image = image("tv_picture", tv_pixels())
    b.inputs["Base Color"].default_value = (0.02, 0.02, 0.02, 1.0)
    nt.links.new(tv.outputs["Color"], b.inputs["Emission Color"])
    b.inputs["Emission Strength"].default_value = 3.0

    rug, nt, b = node_material("Rug")
    noise = nt.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 6.0
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.35, 0.05, 0.05, 1.0)
    ramp.color_ramp.elements[1].color = (0.85, 0.6, 0.3, 1.0)
    nt.links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], b.inputs["Base Color"])

    fabric, _, b = node_material("Sofa")
    b.inputs["Base Color"].default_value = (0.18, 0.3, 0.45, 1.0)
    b.inputs["Roughness"].default_value = 0.8
    dark, _, b = node_material("DarkWood")
    b.inputs["Base Color"].default_value = (0.12, 0.07, 0.04, 1.0)
    vase, nt, b = node_material("PaintedVase")
    attr = nt.nodes.new("ShaderNodeVertexColor")
    attr.layer_name = "Paint"
    nt.links.new(attr.outputs["Color"], b.inputs["Base Color"])

    # the room: 6 x 5 x 2.8 m, faces inwards
    W, D, H = 6.0, 5.0, 2.8
    mesh("Floor", [(0, 0, 0), (W, 0, 0), (W, D, 0), (0, D, 0)], [(0, 1, 2, 3)], floor)
    mesh("Ceiling", [(0, 0, H), (W, 0, H), (W, D, H), (0, D, H)], [(0, 1, 2, 3)], plaster, flip=True)
    mesh("BackWall", [(0, D, 0), (W, D, 0), (W, D, H), (0, D, H)], [(0, 1, 2, 3)], tiles)
    mesh("LeftWall", [(0, 0, 0), (0, D, 0), (0, D, H), (0, 0, H)], [(0, 1, 2, 3)], plaster, flip=True)
    # right wall with a door opening (x = W, y in [1.5, 2.5], z < 2.1)
    mesh("RightWall", [(W, 0, 0), (W, 1.5, 0), (W, 1.5, H), (W, 0, H)], [(0, 1, 2, 3)], plaster)
    mesh("RightWall2", [(W, 2.5, 0), (W, D, 0), (W, D, H), (W, 2.5, H)], [(0, 1, 2, 3)], plaster)
    mesh("RightWall3", [(W, 1.5, 2.1), (W, 2.5, 2.1), (W, 2.5, H), (W, 1.5, H)], [(0, 1, 2, 3)], plaster)
    mesh("FrontWall", [(0, 0, 0), (W, 0, 0), (W, 0, H), (0, 0, H)], [(0, 1, 2, 3)], plaster, flip=True)
    box("DoorPane", (W - 0.01, 1.55, 0.02), (W + 0.01, 2.45, 2.05), glass)
    box("DoorFrame", (W - 0.03, 1.45, 0.0), (W + 0.03, 1.55, 2.15), dark)
    box("DoorFrame2", (W - 0.03, 2.45, 0.0), (W + 0.03, 2.55, 2.15), dark)
    box("Mirror", (0.01, 1.5, 0.9), (0.03, 3.2, 2.1), mirror)
    box("TVBody", (2.3, D - 0.12, 1.0), (3.9, D - 0.04, 1.95), dark)
    mesh("TVScreen", [(2.35, D - 0.121, 1.05), (3.85, D - 0.121, 1.05), (3.85, D - 0.121, 1.9),
                      (2.35, D - 0.121, 1.9)], [(0, 1, 2, 3)], screen, uv_scale=1 / 1.5, flip=True)
    # one quad whose UVs span [0, 1] (until session 16 its Noise was baked over
    # them: a box's six faces in metres overlapped outside [0, 1] and baked
    # nothing, the rug rendered as the ramp's first colour)
    mesh("Rug", [(1.5, 1.2, 0.01), (4.5, 1.2, 0.01), (4.5, 3.6, 0.01), (1.5, 3.6, 0.01)], [(0, 1, 2, 3)], rug,
         uv_scale=(1 / 3.0, 1 / 2.4), uv_offset=(-0.5, -0.5))
    box("SofaSeat", (1.6, 0.4, 0.0), (4.4, 1.2, 0.45), fabric)
    box("SofaBack", (1.6, 0.2, 0.0), (4.4, 0.4, 0.9), fabric)
    box("TableTop", (2.4, 2.0, 0.4), (3.6, 2.8, 0.45), floor)
    for i, (x, y) in enumerate(((2.45, 2.05), (3.5, 2.05), (2.45, 2.7), (3.5, 2.7))):
        box(f"TableLeg{i}", (x, y, 0.0), (x + 0.05, y + 0.05, 0.4), dark)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.15, location=(3.0, 2.4, 0.6), segments=24, ring_count=12)
    v = bpy.context.object
    v.name = "Vase"
    v.data.materials.append(vase)
    col = v.data.color_attributes.new("Paint", "FLOAT_COLOR", "POINT")
    co = np.array([p.co[:] for p in v.data.vertices])
    paint = np.ones((len(co), 4), np.float32)
    paint[:, 0] = 0.5 + 0.4 * np.sin(co[:, 2] * 40)
    paint[:, 1] = 0.3
    paint[:, 2] = 0.5 + 0.4 * np.cos(co[:, 2] * 40)
    col.data.foreach_set("color", paint.ravel())

    # 2,304 ceiling lamps: 4 panels of 24 x 24 small point lights
    n_side = 24
    total = 0
    for px0, py0 in ((1.0, 1.0), (3.6, 1.0), (1.0, 3.0), (3.6, 3.0)):
        for i in range(n_side):
            for j in range(n_side):
                light = bpy.data.lights.new(f"Lamp{total}", "POINT")
                light.energy = 0.35
                light.shadow_soft_size = 0.0
                light.color = (1.0, 0.92, 0.8)
                ob = bpy.data.objects.new(f"Lamp{total}", light)
                ob.location = (px0 + 1.4 * i / (n_side - 1), py0 + 1.0 * j / (n_side - 1), H - 0.05)
                scene.collection.objects.link(ob)
                total += 1

    cam = bpy.data.cameras.new("Camera")
    cam.lens = 20.0
    cam_ob = bpy.data.objects.new("Camera", cam)
    cam_ob.location = (0.6, 0.35, 1.55)
    scene.collection.objects.link(cam_ob)
    cam_ob.rotation_euler = (Vector((4.2, 4.4, 0.9)) - cam_ob.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam_ob
    scene.render.resolution_x = 640
    scene.render.resolution_y = 480
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene["lightcuts_engine"] = "LIGHTCUTS"
    scene["credits"] = "Lightcuts for Blender, blend_scenes/make_interior.py (all textures procedural)"
    scene.render.engine = "LIGHTCUTS" if register_engine() else "CYCLES"
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    bpy.context.preferences.filepaths.save_version = 0
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out_path), compress=True)
    print(f"make_interior: {total} lamps, engine {scene.render.engine} -> {out_path} "
          f"({os.path.getsize(out_path) / 1e6:.2f} MB)")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if "--" in argv:
        argv = argv[argv.index("--") + 1:]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "interior.blend"))
    args = ap.parse_args(argv)
    build(args.out)


if __name__ == "__main__":
    main()
