"""Matched scenes for per-hit materials (issue 13), built in code with bpy:
the same scene is rendered by Cycles (tests/data/make_texture_refs.py,
once, kept as EXR) and by the Lightcuts engine (tests/addon/test_textures_cycles.py).

Every scene: 64 x 48 pixels, a black world unless said, Lambert (Diffuse
BSDF roughness 0) surfaces whose colour or normal comes from nodes, lit by
suns (angle 0) so that direct light is exact in both renderers:

- ``checker_srgb`` / ``checker_linear``: a floor plane UV-mapped with an
  8 x 8 red/green/blue/grey checker image (a byte image in sRGB, or a float
  image read as Non-Color), Closest and Linear lookups on two planes;
- ``mapping``: the same image through a Mapping node (rotation 30 degrees,
  scale 2, location) on the UVs, Repeat and Extend;
- ``color_attr``: a 12 x 8 grid with a per-corner colour attribute into a
  Diffuse BSDF's Color;
- ``ramp``: a Gradient texture (Generated coordinates) through a 4-stop
  Color Ramp;
- ``normal_map``: a wall with a tangent-space normal-map image (ridges,
  Non-Color) under a grazing sun;
- ``bump``: the same wall with a Bump node on a smooth height image;
- ``noise``: a floor whose colour is a Noise Texture (evaluated per hit,
  lightcuts_core.noise);
- ``gabor``: a floor whose grey colour is a Gabor Texture (evaluated per
  hit since session 16, lightcuts_core.gabor; baked through Cycles before);
- ``environment``: a floor whose colour is an Environment Texture of a
  smooth image on centred Generated coordinates (evaluated per hit since
  session 17, lightcuts_core.environment_texture; baked through Cycles
  before);
- ``sky``: a floor whose colour is a Sky Texture (Multiple Scattering, no
  sun disc) of the directions (Generated x - 0.5, y - 0.5, 0.4) (not
  evaluated natively on a surface: baked through Cycles by the add-on);
- ``default``: a material-less cube on a material-less floor under a
  uniform world and a 5 degree sun (Blender's default surface).
- ``udim``: a floor whose UVs span [0, 2]^2 under a UDIM image of tiles
  1001, 1002 and 1011 (PNG files written at each build, ``udim_tiles``; a
  4 x 4 two-colour checker of its own colours each); tile 1012 is missing.
"""

from __future__ import annotations

import math
import os

import bpy
import numpy as np
from mathutils import Vector

from tools.bench.cycles_reference import cycles_settings as _cycles_settings
from tools.bench.cycles_reference import diffuse_material

KINDS = ("checker_srgb", "checker_linear", "mapping", "color_attr", "ramp", "normal_map", "bump",
         "noise", "default", "udim", "gabor", "environment", "sky")
WIDTH, HEIGHT = 64, 48
# Cycles samples per kind for the references (pixel-centre sampling: only
# the world light of "default" is noisy)
SAMPLES = {"default": 2048}
DEFAULT_SAMPLES = 64


def _aim(ob, target):
    direction = Vector(target) - ob.location
    ob.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def _scene(world_strength=0.0, world_colour=(1, 1, 1)):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x = WIDTH
    scene.render.resolution_y = HEIGHT
    scene.render.resolution_percentage = 100
    world = bpy.data.worlds.new("World")
    scene.world = world
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs["Color"].default_value = (*world_colour, 1.0)
    bg.inputs["Strength"].default_value = world_strength
    return scene


def _camera(scene, location, target, fov=50.0):
    cam = bpy.data.cameras.new("Camera")
    cam.lens_unit = "FOV"
    cam.angle = math.radians(fov)
    cam.clip_start = 0.05
    cam.clip_end = 100.0
    ob = bpy.data.objects.new("Camera", cam)
    ob.location = location
    scene.collection.objects.link(ob)
    _aim(ob, target)
    scene.camera = ob
    return ob


def _sun(scene, name, elevation_deg, azimuth_deg, strength, colour=(1, 1, 1), angle=0.0):
    light = bpy.data.lights.new(name, "SUN")
    light.energy = strength
    light.color = colour
    light.angle = math.radians(angle)
    ob = bpy.data.objects.new(name, light)
    # the sun shines along its -Z: rotate so that -Z points down towards the scene
    el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
    to_light = Vector((math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)))
    ob.rotation_euler = (-to_light).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(ob)
    return ob


def _grid(name, nx, ny, sx, sy, uv_scale=1.0):
    """A flat nx x ny grid of quads in z = 0, size sx x sy, centred, with a
    UV map over [0, uv_scale]^2."""
    xs = np.linspace(-sx / 2, sx / 2, nx + 1)
    ys = np.linspace(-sy / 2, sy / 2, ny + 1)
    verts = [(x, y, 0.0) for y in ys for x in xs]
    faces = [(j * (nx + 1) + i, j * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i)
             for j in range(ny) for i in range(nx)]
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.validate()
    uv = me.uv_layers.new(name="UVMap")
    corner_vert = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", corner_vert)
    co = np.array(verts)[corner_vert]
    uvs = np.stack([(co[:, 0] + sx / 2) / sx, (co[:, 1] + sy / 2) / sy], axis=1) * uv_scale
    uv.uv.foreach_set("vector", uvs.astype(np.float32).ravel())
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _node_material(name):
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != "ShaderNodeOutputMaterial":
            nt.nodes.remove(node)
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Roughness"].default_value = 0.0
    nt.links.new(bsdf.outputs[0], out.inputs["Surface"])
    return mat, nt, bsdf


CHECKER_COLOURS = np.array([[0.9, 0.1, 0.1], [0.1, 0.8, 0.15], [0.15, 0.2, 0.9], [0.6, 0.6, 0.6]])


def checker_image(name, linear: bool, n=8):
    """An n x n image of four colours in a 2 x 2 tiled pattern with a
    diagonal twist; sRGB bytes, or float pixels read as Non-Color."""
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    idx = ((i + j) % 2) + 2 * ((i // 2 + j // 3) % 2)
    px = np.ones((n, n, 4), np.float32)
    px[..., :3] = CHECKER_COLOURS[idx]
    return file_image(name, px, linear, "Non-Color" if linear else "sRGB")


def file_image(name, px, float_file: bool, colorspace: str):
    """An image of pixels px (H,W,4), row 0 at the bottom, saved to a
    temporary PNG (8 bit) or EXR (float) and loaded back packed (Cycles
    renders generated in-memory images black)."""
    import tempfile
    h, w = px.shape[:2]
    tmp = bpy.data.images.new(name + "_tmp", w, h, alpha=False, float_buffer=float_file)
    tmp.pixels.foreach_set(np.ascontiguousarray(px, np.float32).ravel())
    path = os.path.join(tempfile.mkdtemp(prefix="lc-tex-"), name + (".exr" if float_file else ".png"))
    tmp.filepath_raw = path
    tmp.file_format = "OPEN_EXR" if float_file else "PNG"
    tmp.save()
    bpy.data.images.remove(tmp)
    image = bpy.data.images.load(path)
    image.name = name
    image.colorspace_settings.name = colorspace
    image.pack()
    return image


def _image_node(nt, image, interpolation="Linear", extension="REPEAT"):
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.interpolation = interpolation
    tex.extension = extension
    return tex


def _floor_view(scene):
    _camera(scene, (0.0, -4.2, 3.2), (0.0, 0.2, 0.0))
    _sun(scene, "Sun", 55, -60, 3.0)
    _sun(scene, "SunWarm", 30, 150, 1.5, colour=(1.0, 0.85, 0.6))


def build_checker(linear: bool):
    scene = _scene()
    image = checker_image("Checker", linear)
    for k, (interp, x) in enumerate((("Closest", -1.3), ("Linear", 1.3))):
        mat, nt, bsdf = _node_material(f"Checker{interp}")
        tex = _image_node(nt, image, interp)
        nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
        ob = _grid(f"Plane{interp}", 1, 1, 2.4, 4.0, uv_scale=1.0)
        ob.location = (x, 0.0, 0.0)
        ob.data.materials.append(mat)
    _floor_view(scene)
    return scene


def build_mapping():
    scene = _scene()
    image = checker_image("Checker", False)
    for k, (ext, x) in enumerate((("REPEAT", -1.3), ("EXTEND", 1.3))):
        mat, nt, bsdf = _node_material(f"Mapped{ext}")
        tex = _image_node(nt, image, "Linear", ext)
        mapping = nt.nodes.new("ShaderNodeMapping")
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(30))
        mapping.inputs["Scale"].default_value = (1.5, 2.0, 1.0)
        mapping.inputs["Location"].default_value = (0.1, -0.2, 0.0)
        coords = nt.nodes.new("ShaderNodeTexCoord")
        nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
        nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
        nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
        ob = _grid(f"Plane{ext}", 1, 1, 2.4, 4.0)
        ob.location = (x, 0.0, 0.0)
        ob.data.materials.append(mat)
    _floor_view(scene)
    return scene


def build_color_attr():
    scene = _scene()
    ob = _grid("Grid", 12, 8, 5.0, 4.0)
    me = ob.data
    attr = me.color_attributes.new("Paint", "FLOAT_COLOR", "CORNER")
    rng = np.random.default_rng(7)
    n = len(me.loops)
    cols = np.ones((n, 4), np.float32)
    cols[:, :3] = rng.uniform(0.05, 0.95, (n, 3))
    attr.data.foreach_set("color", cols.ravel())
    mat, nt, bsdf = _node_material("Painted")
    node = nt.nodes.new("ShaderNodeVertexColor")
    node.layer_name = "Paint"
    nt.links.new(node.outputs["Color"], bsdf.inputs["Color"])
    me.materials.append(mat)
    _floor_view(scene)
    return scene


def build_ramp():
    scene = _scene()
    ob = _grid("Plane", 6, 4, 5.0, 4.0)
    mat, nt, bsdf = _node_material("Ramped")
    coords = nt.nodes.new("ShaderNodeTexCoord")
    grad = nt.nodes.new("ShaderNodeTexGradient")
    grad.gradient_type = "QUADRATIC_SPHERE"
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Location"].default_value = (-0.5, -0.5, 0.0)
    mapping.inputs["Scale"].default_value = (1.6, 1.6, 1.0)
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    els = ramp.color_ramp.elements
    els[0].position, els[0].color = 0.1, (0.9, 0.2, 0.1, 1.0)
    els[1].position, els[1].color = 0.8, (0.1, 0.3, 0.9, 1.0)
    e = els.new(0.45)
    e.color = (0.95, 0.9, 0.2, 1.0)
    nt.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], grad.inputs["Vector"])
    nt.links.new(grad.outputs["Fac"], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], bsdf.inputs["Color"])
    ob.data.materials.append(mat)
    _floor_view(scene)
    return scene


def ridge_image(name, n=64, kind="normal"):
    """Ridges along u: a height h(u) = 0.5 + 0.5 sin(2 pi 4 u); as a
    tangent-space normal map (Non-Color) or as the height itself."""
    u = (np.arange(n) + 0.5) / n
    slope = 0.5 * 2 * math.pi * 4 * np.cos(2 * math.pi * 4 * u) * 0.08
    px = np.ones((n, n, 4), np.float32)
    if kind == "normal":
        nrm = np.stack([-slope, np.zeros(n), np.ones(n)], axis=1)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        px[..., :3] = (0.5 + 0.5 * nrm)[None, :, :]
    else:
        h = 0.5 + 0.5 * np.sin(2 * math.pi * 4 * u)
        px[..., :3] = h[None, :, None]
    return file_image(name, px, True, "Non-Color")


def _wall_view(scene):
    _camera(scene, (0.0, -4.5, 1.2), (0.0, 0.0, 1.2), fov=45)
    # grazing: 15 degrees above the wall's plane, from the side
    light = bpy.data.lights.new("Grazing", "SUN")
    light.energy = 4.0
    light.angle = 0.0
    ob = bpy.data.objects.new("Grazing", light)
    to_light = Vector((math.cos(math.radians(15)), -math.sin(math.radians(15)), 0.25)).normalized()
    ob.rotation_euler = (-to_light).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(ob)
    _sun(scene, "Fill", 40, -90, 0.6)


def _wall(name):
    ob = _grid(name, 1, 1, 4.0, 2.4)
    ob.rotation_euler = (math.radians(90), 0.0, 0.0)  # faces -Y, towards the camera
    ob.location = (0.0, 0.0, 1.2)
    return ob


def build_normal_map():
    scene = _scene()
    image = ridge_image("Ridges", kind="normal")
    mat, nt, bsdf = _node_material("NormalMapped")
    bsdf.inputs["Color"].default_value = (0.8, 0.75, 0.7, 1.0)
    tex = _image_node(nt, image)
    nmap = nt.nodes.new("ShaderNodeNormalMap")
    nmap.inputs["Strength"].default_value = 1.0
    nt.links.new(tex.outputs["Color"], nmap.inputs["Color"])
    nt.links.new(nmap.outputs["Normal"], bsdf.inputs["Normal"])
    _wall("Wall").data.materials.append(mat)
    _wall_view(scene)
    return scene


def build_bump():
    scene = _scene()
    image = ridge_image("Height", kind="height")
    mat, nt, bsdf = _node_material("Bumped")
    bsdf.inputs["Color"].default_value = (0.8, 0.75, 0.7, 1.0)
    tex = _image_node(nt, image)
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = 1.0
    bump.inputs["Distance"].default_value = 0.02
    nt.links.new(tex.outputs["Color"], bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    _wall("Wall").data.materials.append(mat)
    _wall_view(scene)
    return scene


def build_noise():
    scene = _scene()
    ob = _grid("Plane", 1, 1, 5.0, 4.0)
    mat, nt, bsdf = _node_material("Noisy")
    noise = nt.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 3.0
    noise.inputs["Detail"].default_value = 2.0
    nt.links.new(noise.outputs["Color"], bsdf.inputs["Color"])
    ob.data.materials.append(mat)
    _floor_view(scene)
    return scene


def build_gabor():
    """A Gabor Texture (evaluated per hit) as the plane's grey Color."""
    scene = _scene()
    ob = _grid("Plane", 1, 1, 5.0, 4.0)
    mat, nt, bsdf = _node_material("Gabor")
    gabor = nt.nodes.new("ShaderNodeTexGabor")
    gabor.inputs["Scale"].default_value = 3.0
    nt.links.new(gabor.outputs["Value"], bsdf.inputs["Color"])
    ob.data.materials.append(mat)
    _floor_view(scene)
    return scene


def build_sky():
    """A Sky Texture (Multiple Scattering, no sun disc: not evaluated
    natively on a surface, baked through Cycles) of the directions
    (Generated x - 0.5, Generated y - 0.5, 0.4), all above the horizon, as
    the plane's Color."""
    scene = _scene()
    ob = _grid("Plane", 1, 1, 5.0, 4.0)
    mat, nt, bsdf = _node_material("Sky")
    sky = nt.nodes.new("ShaderNodeTexSky")
    sky.sky_type = "MULTIPLE_SCATTERING"
    sky.sun_disc = False
    sky.sun_elevation = math.radians(20.0)
    coords = nt.nodes.new("ShaderNodeTexCoord")
    flat = nt.nodes.new("ShaderNodeVectorMath")
    flat.operation = "MULTIPLY"
    flat.inputs[1].default_value = (1.0, 1.0, 0.0)
    lift = nt.nodes.new("ShaderNodeVectorMath")
    lift.operation = "ADD"
    lift.inputs[1].default_value = (-0.5, -0.5, 0.4)
    nt.links.new(coords.outputs["Generated"], flat.inputs[0])
    nt.links.new(flat.outputs["Vector"], lift.inputs[0])
    nt.links.new(lift.outputs["Vector"], sky.inputs["Vector"])
    nt.links.new(sky.outputs["Color"], bsdf.inputs["Color"])
    ob.data.materials.append(mat)
    _floor_view(scene)
    return scene


def build_environment():
    """An Environment Texture (evaluated per hit since session 17; baked
    through Cycles before) of a smooth float image (Non-Color), its Vector the
    Generated coordinates minus (0.5, 0.5, 0) (directions all around), as
    the plane's Color."""
    scene = _scene()
    ob = _grid("Plane", 1, 1, 5.0, 4.0)
    mat, nt, bsdf = _node_material("Environment")
    u, v = np.meshgrid(np.linspace(0.0, 1.0, 64), np.linspace(0.0, 1.0, 32))
    px = np.ones((32, 64, 4), np.float32)
    px[..., 0] = 0.5 + 0.4 * np.sin(2 * np.pi * u)
    px[..., 1] = 0.5 + 0.3 * np.cos(np.pi * v)
    px[..., 2] = 0.2 + 0.6 * u
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = file_image("Surroundings", px, True, "Non-Color")
    coords = nt.nodes.new("ShaderNodeTexCoord")
    centre = nt.nodes.new("ShaderNodeVectorMath")
    centre.operation = "SUBTRACT"
    centre.inputs[1].default_value = (0.5, 0.5, 0.0)
    nt.links.new(coords.outputs["Generated"], centre.inputs[0])
    nt.links.new(centre.outputs["Vector"], env.inputs["Vector"])
    nt.links.new(env.outputs["Color"], bsdf.inputs["Color"])
    ob.data.materials.append(mat)
    _floor_view(scene)
    return scene


def build_default():
    scene = _scene(world_strength=1.0, world_colour=(0.5, 0.6, 0.7))
    bpy.ops.mesh.primitive_cube_add(size=1.6, location=(0.0, 0.3, 0.8))
    cube = bpy.context.object
    cube.rotation_euler = (0.0, 0.0, math.radians(25))
    floor = _grid("Floor", 1, 1, 8.0, 8.0)
    del floor
    _camera(scene, (0.0, -4.6, 3.0), (0.0, 0.2, 0.5))
    _sun(scene, "Sun", 50, -40, 3.0, angle=5.0)
    return scene


UDIM_COLOURS = {1001: ((0.9, 0.1, 0.1), (0.9, 0.8, 0.2)), 1002: ((0.1, 0.8, 0.15), (0.2, 0.3, 0.3)),
                1011: ((0.15, 0.2, 0.9), (0.8, 0.8, 0.8))}


def udim_tiles(directory, n=4):
    """Write tex.<tile>.png (8-bit, n x n: a checker of the tile's two
    UDIM_COLOURS, the first at texel (0, 0)) into directory; the path with
    Blender's <UDIM> token."""
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    for tile, (a, b) in UDIM_COLOURS.items():
        px = np.ones((n, n, 4), np.float32)
        px[..., :3] = np.where(((i + j) % 2 == 0)[..., None], a, b)
        tmp = bpy.data.images.new(f"tile{tile}", n, n, alpha=False)
        tmp.pixels.foreach_set(px.ravel())
        tmp.filepath_raw = os.path.join(directory, f"tex.{tile}.png")
        tmp.file_format = "PNG"
        tmp.save()
        bpy.data.images.remove(tmp)
    return os.path.join(directory, "tex.<UDIM>.png")


def build_udim():
    import tempfile
    scene = _scene()
    path = udim_tiles(tempfile.mkdtemp(prefix="lc-udim-"))
    image = bpy.data.images.load(path.replace("<UDIM>", "1001"))
    image.name = "Tiles"
    image.source = "TILED"          # (Blender finds the other tiles' files)
    mat, nt, bsdf = _node_material("Tiled")
    tex = _image_node(nt, image, "Closest")
    nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
    ob = _grid("Floor", 1, 1, 4.4, 4.4, uv_scale=2.0)
    ob.data.materials.append(mat)
    _camera(scene, (0.0, -4.6, 4.2), (0.0, 0.3, 0.0))
    _sun(scene, "Sun", 55, -60, 3.0)
    return scene


BUILDERS = {
    "checker_srgb": lambda: build_checker(False),
    "checker_linear": lambda: build_checker(True),
    "mapping": build_mapping,
    "color_attr": build_color_attr,
    "ramp": build_ramp,
    "normal_map": build_normal_map,
    "bump": build_bump,
    "noise": build_noise,
    "gabor": build_gabor,
    "environment": build_environment,
    "sky": build_sky,
    "default": build_default,
    "udim": build_udim,
}


def build_scene(kind: str):
    if kind not in BUILDERS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = BUILDERS[kind]()
    bpy.context.view_layer.update()
    return scene


def cycles_settings(scene, samples: int, seed: int = 1, threads: int = 2):
    return _cycles_settings(scene, samples, seed, threads)


__all__ = ["KINDS", "build_scene", "cycles_settings", "diffuse_material"]
