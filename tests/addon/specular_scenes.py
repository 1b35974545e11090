"""Matched scenes for specular paths (issue 13, items 4, 5 and 7), built in
code with bpy and rendered by Cycles once (tests/data/make_specular_refs.py)
and by the Lightcuts engine (tests/addon/test_specular_cycles.py).

Every scene: the matched scenes' floor (tests/addon/matched_scenes.py), a
back wall, Diffuse BSDF (Lambert) materials for the lit surroundings, one
specular object of the kind, a black world unless said, 80 x 60 pixels.
Cycles runs direct light plus specular bounces and no diffuse bounces
(``cycles_settings_specular``: max 8, glossy 4, transmission 8, transparent
8, diffuse 0, pixel-centre Gaussian 0.01 px filter): the Lightcuts engine
reads the same limits from ``scene.cycles``.

Kinds:
- ``glass_sphere``: a smooth Glass BSDF sphere (IOR 1.45) in front of the lit wall.
- ``glass_pane``: a 3 cm thick Glass BSDF window pane (IOR 1.5) before the wall.
- ``refraction_pane``: glass_pane's pane as a Refraction BSDF (no
  reflection, no Fresnel: Cycles' refraction-only closure).
- ``tinted_glass_pane``: glass_pane's pane as a Principled BSDF of
  Transmission 1 (IOR 1.5, roughness 0, Base Color (0.95, 1, 0.97)) and
  Specular Tint (1, 0.3, 0): Cycles tints the glass's Fresnel (generalized
  Schlick f0 = F0 T), the refraction (1 - mix(F0 T, 1, s)) per channel.
- ``mirror``: a Glossy BSDF of roughness 0 (a perfect mirror) showing the boxes.
- ``metal``: a Principled metal (metallic 1, roughness 0.05) reflecting an area light.
- ``leaf``: a Principled card of Alpha 0.35 before the wall (its shadow transparent).
- ``leaf_texture``: a Principled card whose Base Color and Alpha are an image
  texture's (a leaf cut out of an RGBA PNG) before the wall.
- ``screen``: an Emission screen seen directly and in a mirror.
- ``glossy_sky``: a Principled cube of roughness 0.3 under a uniform world and a 5 deg sun
  (glossy bounces 0: the lobe sees the sky and the sun, not the lit floor).
- ``sphere_mirror``: the mirror showing a point light of radius 0.3 m (Soft
  Falloff on, Blender's default: Cycles draws a disk facing the ray) and a
  spot of radius 0.15 m (Soft Falloff off: a sphere) whose cone edge crosses
  its reflection, both in front of the mirror, out of the camera's view.
- ``glossy_env``: glossy_sky's cube under an image world (``env_sky_image``:
  a blue gradient sky, a bright warm glow, a dark ground; an Environment
  Texture of a packed float image) on a floor to the horizon (the camera
  sees no background: the core's is the map's mean), no sun.
- ``sun_mirror``: a mirror lying on the floor before the boxes reflecting
  a sun of angle 8 deg (its disk seen by glossy rays, as Cycles' defaults),
  no back wall.
- ``glossy_floor``: the floor a Glossy BSDF of roughness 0.3 (GGX) reflecting
  a lit coloured (red) back wall and the boxes: its glossy bounce (glossy
  indirect light, specular.py's glossy rays) is most of the floor's light.
- ``rough_glass_pane``: glass_pane's pane of roughness 0.3 (Multiscatter
  GGX, Blender's default) before a lit checker wall (a Checker Texture),
  blurred through the frosted glass.
- ``rough_glass_sphere``: glass_sphere's sphere of roughness 0.3.
- ``rough_refraction_pane``: rough_glass_pane's pane as a Refraction BSDF
  of roughness 0.3 (GGX; no reflection, no Fresnel: Cycles' refraction-only
  closure, no energy compensation).
- ``beckmann_glass_pane``: rough_glass_pane's pane with the Beckmann
  distribution (Cycles' Beckmann glass: Beckmann D and Smith G, no
  multiscatter compensation).
- ``rough_glass_backlit``: rough_glass_pane with a point lamp between the
  pane and the wall: the pane glows with the light that reaches its far
  face through the BTDF (Cycles' next-event estimation inside the glass).
"""

from __future__ import annotations

import math
import os

import bpy
from mathutils import Vector

import matched_scenes as ms
from tools.bench.cycles_reference import cycles_settings as _cycles_settings

KINDS = ("glass_sphere", "glass_pane", "mirror", "metal", "leaf", "screen", "glossy_sky", "leaf_texture",
         "sphere_mirror", "glossy_env", "sun_mirror", "glossy_floor", "rough_glass_pane", "rough_glass_sphere",
         "refraction_pane", "tinted_glass_pane", "rough_refraction_pane",
         "beckmann_glass_pane", "rough_glass_backlit")
# Built but not matched by test_specular_cycles (none now: rough_glass_backlit,
# the lamp's light through the rough glass's BTDF, is matched since its
# transmission lobe, lightcuts_core/dielectric.py)
PENDING_KINDS = ()
# (the rough glass's roughness)
ROUGH_GLASS = 0.3
WIDTH, HEIGHT = 80, 60
BOUNCES = dict(max_bounces=8, glossy_bounces=4, transmission_bounces=8, transparent_max_bounces=8)


def _material(name, kind, **inputs):
    """A material of one shader node of bl_idname ``kind`` with constant inputs."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != "ShaderNodeOutputMaterial":
            nt.nodes.remove(node)
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    node = nt.nodes.new(kind)
    for key, value in inputs.items():
        if key.startswith("prop_"):
            setattr(node, key[5:], value)
            continue
        socket = node.inputs[key]
        if isinstance(value, tuple) and len(value) == 3 and socket.type == "RGBA":
            value = (*value, 1.0)
        socket.default_value = value
    nt.links.new(node.outputs[0], out.inputs["Surface"])
    return mat


def leaf_image(name="Leaf", n=64):
    """An n x n RGBA leaf: alpha 1 inside a pointed ellipse (less a few
    holes), 0 outside; green with a lighter midrib inside, the same green
    under alpha 0 (no colour to bleed at the cut). Saved as an 8-bit PNG and
    loaded back packed (Cycles renders generated in-memory images black)."""
    import tempfile

    import numpy as np
    u, v = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n)   # row 0 at the bottom
    x, y = (u - 0.5) / 0.46, (v - 0.5) / 0.34
    inside = x * x + (y / (1 - 0.55 * np.abs(x))) ** 2 <= 1
    for cx, cy, r in ((0.3, 0.62, 0.05), (0.62, 0.38, 0.04), (0.72, 0.6, 0.035)):
        inside &= (u - cx) ** 2 + (v - cy) ** 2 > r * r
    px = np.zeros((n, n, 4), np.float32)
    px[..., 0:3] = (0.2, 0.55, 0.12)
    rib = inside & (np.abs(v - 0.5) < 0.025) & (np.abs(x) < 0.8)
    px[rib, 0:3] = (0.55, 0.75, 0.3)
    px[..., 3] = inside
    tmp = bpy.data.images.new(name + "_tmp", n, n, alpha=True)
    tmp.pixels.foreach_set(px.ravel())
    path = os.path.join(tempfile.mkdtemp(prefix="lc-leaf-"), name + ".png")
    tmp.filepath_raw = path
    tmp.file_format = "PNG"
    tmp.save()
    bpy.data.images.remove(tmp)
    image = bpy.data.images.load(path)
    image.name = name
    image.pack()
    return image


def _leaf_card(scene):
    """A card whose Principled Base Color and Alpha are an image texture's
    Color and Alpha (leaf_image), UV-mapped over the card, in front of the
    lit wall (the ``leaf`` card's place)."""
    mat = bpy.data.materials.new("LeafTexture")
    nt = mat.node_tree
    bsdf = next(nd for nd in nt.nodes if nd.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Roughness"].default_value = 0.5
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = leaf_image()
    tex.interpolation = "Linear"
    nt.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    nt.links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])
    ob = _quad(scene, "LeafCard", [(-1.0, 0.2, 0.4), (0.8, 0.6, 0.4), (0.8, 0.6, 1.9), (-1.0, 0.2, 1.9)], mat)
    me = ob.data
    uv = me.uv_layers.new(name="UVMap")
    corner_uv = {0: (0.0, 0.0), 1: (1.0, 0.0), 2: (1.0, 1.0), 3: (0.0, 1.0)}
    for loop in me.loops:
        uv.data[loop.index].uv = corner_uv[loop.vertex_index]
    return ob


def env_sky_image(h=64, w=128):
    """(h, w, 3) float32 equirectangular sky, row 0 at the top (v = 1): a
    blue gradient above the horizon, a dark ground and a bright warm glow
    (a Gaussian of 10 deg, about two thirds of the map's power) at
    elevation 40 deg behind the camera's left, so the cube's top face
    reflects the plain sky, where the samples are sparse."""
    import numpy as np
    rows, cols = np.mgrid[0:h, 0:w]
    elev = math.pi * (0.5 - (rows + 0.5) / h)                # v = 1 - (row + 0.5) / h
    azim = math.pi - 2 * math.pi * (cols + 0.5) / w          # Blender: u = 0.5 - atan2(y, x) / (2 pi)
    d = np.stack([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)], -1)
    sky = np.where(elev[..., None] > 0,
                   np.array([0.25, 0.4, 0.85]) * (0.5 + 0.6 * np.sin(np.maximum(elev, 0)))[..., None],
                   np.array([0.08, 0.07, 0.06]))
    g_el, g_az = math.radians(40.0), math.radians(-120.0)
    glow_dir = np.array([math.cos(g_el) * math.cos(g_az), math.cos(g_el) * math.sin(g_az), math.sin(g_el)])
    ang = np.arccos(np.clip(d @ glow_dir, -1, 1))
    glow = np.exp(-0.5 * (ang / math.radians(10.0)) ** 2)[..., None] * np.array([40.0, 34.0, 24.0])
    return (sky + glow).astype(np.float32)


def _packed_float_image(name, rgb):
    """A packed float image of an (H, W, 3) row-0-top array (Blender's
    pixels run bottom-up)."""
    import numpy as np
    h, w = rgb.shape[:2]
    image = bpy.data.images.new(name, w, h, float_buffer=True, alpha=True)
    rgba = np.concatenate([rgb[::-1], np.ones((h, w, 1), np.float32)], axis=-1)
    image.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    image.pack()
    return image


def _quad(scene, name, corners, material):
    return ms._mesh_object(scene, name, corners, [(0, 1, 2, 3)], material)


def _checker_material(name, colour_a, colour_b, scale):
    """A Diffuse BSDF whose colour is a Checker Texture (Generated coordinates)."""
    mat = ms._diffuse_material(name, colour_a)
    nt = mat.node_tree
    diffuse = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
    checker = nt.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Color1"].default_value = (*colour_a, 1.0)
    checker.inputs["Color2"].default_value = (*colour_b, 1.0)
    checker.inputs["Scale"].default_value = scale
    nt.links.new(checker.outputs["Color"], diffuse.inputs["Color"])
    return mat


def _surroundings(scene, wall_y=2.0, wall_colour=(0.7, 0.65, 0.55), checker=False):
    """The back wall and a point light and an area light (invisible to the
    camera, seen in reflections, as Cycles' defaults). checker: the wall a
    checker of wall_colour and a dark grey."""
    wall = (_checker_material("Wall", wall_colour, (0.12, 0.12, 0.14), 12.0) if checker
            else ms._diffuse_material("Wall", wall_colour))
    _quad(scene, "Wall", [(-5, wall_y, 0), (5, wall_y, 0), (5, wall_y, 4), (-5, wall_y, 4)], wall)
    ms._light(scene, "Key", "POINT", (-1.5, -2.0, 3.0), 250.0, colour=(1.0, 0.95, 0.9), shadow_soft_size=0.0)
    ms._light(scene, "Panel", "AREA", (1.2, -1.0, 2.6), 150.0, target=(0.0, 1.0, 0.5), shape="RECTANGLE",
              size=1.0, size_y=0.5)


def _sphere(scene, name, material, location, radius):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=radius, location=location)
    ob = bpy.context.active_object
    ob.name = name
    ob.data.materials.append(material)
    bpy.ops.object.shade_smooth()
    return ob


def _box(scene, name, material, lo, hi):
    v, f = ms._closed_box(lo, hi)
    return ms._mesh_object(scene, name, v, f, material)


def build_scene(kind: str):
    """A fresh bpy state holding the specular matched scene of ``kind``."""
    if kind not in KINDS + PENDING_KINDS:
        raise ValueError(f"kind: expected one of {KINDS + PENDING_KINDS}, got {kind!r}")
    scene = ms._base_scene()
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    if kind == "glossy_floor":
        _surroundings(scene, wall_colour=(0.8, 0.25, 0.15))
        floor = _material("GlossyFloor", "ShaderNodeBsdfGlossy", Color=(0.8, 0.8, 0.8), Roughness=0.3)
        bpy.data.objects["Floor"].data.materials[0] = floor
    elif kind in ("rough_glass_pane", "rough_glass_backlit", "rough_refraction_pane", "beckmann_glass_pane"):
        _surroundings(scene, checker=True)
    elif kind not in ("glossy_sky", "glossy_env", "sun_mirror"):
        _surroundings(scene)
    if kind == "glass_sphere":
        glass = _material("Glass", "ShaderNodeBsdfGlass", Color=(1.0, 1.0, 1.0), Roughness=0.0, IOR=1.45)
        _sphere(scene, "GlassSphere", glass, (0.1, -1.2, 0.75), 0.7)
    elif kind == "glass_pane":
        glass = _material("Pane", "ShaderNodeBsdfGlass", Color=(0.95, 1.0, 0.97), Roughness=0.0, IOR=1.5)
        _box(scene, "Pane", glass, (-1.2, -1.6, 0.2), (1.2, -1.57, 1.8))
    elif kind == "tinted_glass_pane":
        glass = _material("TintedPane", "ShaderNodeBsdfPrincipled", **{
            "Base Color": (0.95, 1.0, 0.97), "Transmission Weight": 1.0, "Roughness": 0.0, "IOR": 1.5,
            "Specular Tint": (1.0, 0.3, 0.0)})
        _box(scene, "Pane", glass, (-1.2, -1.6, 0.2), (1.2, -1.57, 1.8))
    elif kind == "refraction_pane":
        glass = _material("RefractionPane", "ShaderNodeBsdfRefraction", Color=(0.95, 1.0, 0.97), Roughness=0.0,
                          IOR=1.5)
        _box(scene, "Pane", glass, (-1.2, -1.6, 0.2), (1.2, -1.57, 1.8))
    elif kind in ("rough_glass_pane", "rough_glass_backlit"):
        glass = _material("FrostedPane", "ShaderNodeBsdfGlass", Color=(0.95, 1.0, 0.97), Roughness=ROUGH_GLASS,
                          IOR=1.5)
        _box(scene, "Pane", glass, (-1.2, -1.6, 0.2), (1.2, -1.57, 1.8))
        if kind == "rough_glass_backlit":
            ms._light(scene, "Lamp", "POINT", (0.2, -1.2, 1.1), 40.0, colour=(1.0, 0.8, 0.55), shadow_soft_size=0.0)
    elif kind == "rough_refraction_pane":
        glass = _material("FrostedRefraction", "ShaderNodeBsdfRefraction", Color=(0.95, 1.0, 0.97),
                          Roughness=ROUGH_GLASS, IOR=1.5, prop_distribution="GGX")
        _box(scene, "Pane", glass, (-1.2, -1.6, 0.2), (1.2, -1.57, 1.8))
    elif kind == "beckmann_glass_pane":
        glass = _material("BeckmannPane", "ShaderNodeBsdfGlass", Color=(0.95, 1.0, 0.97), Roughness=ROUGH_GLASS,
                          IOR=1.5, prop_distribution="BECKMANN")
        _box(scene, "Pane", glass, (-1.2, -1.6, 0.2), (1.2, -1.57, 1.8))
    elif kind == "rough_glass_sphere":
        glass = _material("FrostedGlass", "ShaderNodeBsdfGlass", Color=(1.0, 1.0, 1.0), Roughness=ROUGH_GLASS,
                          IOR=1.45)
        _sphere(scene, "GlassSphere", glass, (0.1, -1.2, 0.75), 0.7)
    elif kind == "mirror":
        mirror = _material("Mirror", "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9), Roughness=0.0)
        _quad(scene, "Mirror", [(-2.5, 1.2, 0.05), (1.0, 1.9, 0.05), (1.0, 1.9, 2.5), (-2.5, 1.2, 2.5)], mirror)
    elif kind == "metal":
        metal = _material("Metal", "ShaderNodeBsdfPrincipled", **{"Base Color": (0.9, 0.75, 0.5),
                                                                  "Metallic": 1.0, "Roughness": 0.05})
        _quad(scene, "MetalPlate", [(-1.6, -1.5, 0.02), (1.6, -1.5, 0.02), (1.6, 1.2, 0.9), (-1.6, 1.2, 0.9)],
              metal)
    elif kind == "leaf":
        leaf = _material("Leaf", "ShaderNodeBsdfPrincipled", **{"Base Color": (0.2, 0.6, 0.15), "Alpha": 0.35,
                                                                "Roughness": 0.5})
        _quad(scene, "LeafCard", [(-1.0, 0.2, 0.4), (0.8, 0.6, 0.4), (0.8, 0.6, 1.9), (-1.0, 0.2, 1.9)], leaf)
    elif kind == "screen":
        screen = _material("Screen", "ShaderNodeEmission", Color=(0.9, 0.95, 1.0), Strength=3.0)
        _quad(scene, "Screen", [(-1.81, -0.02, 0.7), (-1.19, 1.02, 0.7), (-1.19, 1.02, 1.6), (-1.81, -0.02, 1.6)],
              screen)
        # a mirror on the right turned so that it shows the screen: its normal
        # halves the camera ray and the direction to the screen
        mirror = _material("Mirror", "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9), Roughness=0.0)
        c = Vector((1.5, 1.2, 1.1))
        n = ((Vector((-1.5, 0.5, 1.15)) - c).normalized() - (c - Vector((0.0, -5.0, 3.6))).normalized()).normalized()
        t1 = n.cross(Vector((0, 0, 1))).normalized() * 0.8
        t2 = t1.cross(n).normalized() * 0.9
        _quad(scene, "Mirror", [tuple(c - t1 - t2), tuple(c + t1 - t2), tuple(c + t1 + t2), tuple(c - t1 + t2)],
              mirror)
    elif kind == "leaf_texture":
        _leaf_card(scene)
    elif kind == "sphere_mirror":
        mirror = _material("Mirror", "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9), Roughness=0.0)
        _quad(scene, "Mirror", [(-2.5, 1.2, 0.05), (1.0, 1.9, 0.05), (1.0, 1.9, 2.5), (-2.5, 1.2, 2.5)], mirror)
        ms._light(scene, "Bulb", "POINT", (-1.6, -0.7, 0.9), 80.0, colour=(1.0, 0.85, 0.7), shadow_soft_size=0.3)
        ms._light(scene, "SpotBall", "SPOT", (0.5, 0.2, 0.7), 60.0, target=(0.3, 1.5, 1.1), colour=(0.7, 0.85, 1.0),
                  shadow_soft_size=0.15, use_soft_falloff=False, spot_size=math.radians(70.0), spot_blend=0.4)
    elif kind == "glossy_sky":
        cube = _material("Glossy", "ShaderNodeBsdfPrincipled", **{"Base Color": (0.5, 0.15, 0.1),
                                                                  "Roughness": 0.3})
        _box(scene, "GlossyCube", cube, (-0.6, -1.4, 0.0), (0.6, -0.2, 1.2))
        bg = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
        bg.inputs["Color"].default_value = (0.5, 0.6, 0.8, 1.0)
        bg.inputs["Strength"].default_value = 1.0
        sun = ms._light(scene, "Sun", "SUN", (0, 0, 5), 3.0, angle=math.radians(5.0))
        sun.rotation_euler = (math.radians(40), 0.0, math.radians(-150))
    elif kind == "sun_mirror":
        mirror = _material("Mirror", "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9), Roughness=0.0)
        _quad(scene, "FloorMirror", [(-1.5, -2.6, 0.005), (1.5, -2.6, 0.005), (1.5, -1.1, 0.005),
                                     (-1.5, -1.1, 0.005)], mirror)
        sun = ms._light(scene, "Sun", "SUN", (0, 0, 5), 2.0, colour=(1.0, 0.95, 0.85), angle=math.radians(8.0))
        el = math.radians(46.0)
        to_sun = Vector((-0.15, math.cos(el), math.sin(el))).normalized()
        sun.rotation_euler = (-to_sun).to_track_quat("-Z", "Y").to_euler()
    elif kind == "glossy_env":
        cube = _material("Glossy", "ShaderNodeBsdfPrincipled", **{"Base Color": (0.5, 0.15, 0.1),
                                                                  "Roughness": 0.3})
        _box(scene, "GlossyCube", cube, (-0.6, -1.4, 0.0), (0.6, -0.2, 1.2))
        # a floor to the horizon in view (the camera sees no background)
        bpy.data.objects.remove(bpy.data.objects["Floor"])
        floor = ms._diffuse_material("Ground", ms.FLOOR_COLOUR)
        _quad(scene, "Ground", [(-40, -40, 0), (40, -40, 0), (40, 40, 0), (-40, 40, 0)], floor)
        tree = scene.world.node_tree
        bg = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground")
        env = tree.nodes.new("ShaderNodeTexEnvironment")
        env.image = _packed_float_image("EnvSky", env_sky_image())
        tree.links.new(env.outputs["Color"], bg.inputs["Color"])
        bg.inputs["Strength"].default_value = 1.0
    bpy.context.view_layer.update()
    set_bounces(scene)
    if kind in ("glossy_sky", "glossy_env"):
        # a rough lobe's glossy bounces would see the lit floor (indirect
        # light the engine does not trace); with none Cycles' glossy lobe
        # still sees the world and the sun (emitters, "terminate after
        # transparent"), as the engine's directional lights light it
        scene.cycles.glossy_bounces = 0
    return scene


def set_bounces(scene):
    """The Light Paths limits both renderers use (scene.cycles): BOUNCES,
    no diffuse or volume bounces, no Filter Glossy (the references'; the
    engine honours it, tests/addon/test_filter_glossy_cycles.py)."""
    c = scene.cycles
    for key, value in BOUNCES.items():
        setattr(c, key, value)
    c.diffuse_bounces = 0
    c.volume_bounces = 0
    c.blur_glossy = 0.0
    return scene


def cycles_settings_specular(scene, samples: int, seed: int = 1, threads: int = 2):
    """Pixel-centre Cycles (matched_scenes.cycles_settings) with direct
    light plus specular bounces (the scene's limits of build_scene), no
    diffuse bounces, no glossy filter, caustics on (Cycles' defaults)."""
    limits = {k: getattr(scene.cycles, k) for k in BOUNCES}
    _cycles_settings(scene, samples, seed, threads)
    set_bounces(scene)
    for key, value in limits.items():
        setattr(scene.cycles, key, value)
    scene.cycles.blur_glossy = 0.0
    scene.cycles.caustics_reflective = True
    scene.cycles.caustics_refractive = True
    return scene
