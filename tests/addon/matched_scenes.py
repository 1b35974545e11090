"""Matched test scenes built in code with bpy: the same scene is rendered by
Cycles (tests/data/make_cycles_refs.py, once, kept as EXR) and by the
Lightcuts engine / the exact unit check (tests/data/check_units.py).

Every scene: a 10 x 10 m floor and two open-bottomed boxes (no coplanar
faces, no bottom faces touching the floor), Diffuse BSDF materials
(roughness 0 = Lambert), a black world (Background strength 0) unless the
kind is "world", a perspective camera, 64 x 48 pixels, and a few lights of
one type exercising the conversions (colour, exposure, temperature,
normalize, object scale, cone/blend, shapes, sun angle).

``build_scene(kind)`` resets bpy to an empty factory state and returns the
scene. ``KINDS`` lists the kinds. ``cycles_settings(scene, samples, seed)``
applies the direct-light-only, pixel-centre Cycles settings of
shared/reference/MEASURED.md.
"""

from __future__ import annotations

import math

import bpy
from mathutils import Vector

from tools.bench.cycles_reference import cycles_settings as _cycles_settings
from tools.bench.cycles_reference import diffuse_material as _diffuse_material

KINDS = ("point", "spot", "area", "sun", "world")
WIDTH, HEIGHT = 64, 48

FLOOR_COLOUR = (0.8, 0.8, 0.8)
BOX_A_COLOUR = (0.8, 0.35, 0.2)
BOX_B_COLOUR = (0.25, 0.45, 0.8)


def _mesh_object(scene, name, verts, faces, material, location=(0, 0, 0), rotation_z=0.0):
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.validate()
    me.materials.append(material)
    ob = bpy.data.objects.new(name, me)
    ob.location = location
    ob.rotation_euler = (0.0, 0.0, rotation_z)
    scene.collection.objects.link(ob)
    return ob


def _open_box(sx, sy, sz):
    """Box from z=0 to z=sz without its bottom face (vertices, faces)."""
    x, y = sx / 2, sy / 2
    v = [(-x, -y, 0), (x, -y, 0), (x, y, 0), (-x, y, 0),
         (-x, -y, sz), (x, -y, sz), (x, y, sz), (-x, y, sz)]
    f = [(4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    return v, f


def _aim(ob, target):
    """Rotate ob so that its -Z points at target (lights and cameras)."""
    direction = Vector(target) - ob.location
    ob.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def _light(scene, name, kind, location, energy, target=None, colour=(1, 1, 1), **props):
    light = bpy.data.lights.new(name, kind)
    light.energy = energy
    light.color = colour
    for key, value in props.items():
        setattr(light, key, value)
    ob = bpy.data.objects.new(name, light)
    ob.location = location
    scene.collection.objects.link(ob)
    if target is not None:
        _aim(ob, target)
    # lights never reach the camera in these scenes (and are kept out of view)
    if hasattr(ob, "visible_camera"):
        ob.visible_camera = False
    return ob


def _empty_black_scene(width, height):
    """Factory-empty bpy state: one scene at width x height, a black world."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x = int(width)
    scene.render.resolution_y = int(height)
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    world = bpy.data.worlds.new("World")
    scene.world = world
    world.color = (0, 0, 0)
    if world.node_tree is None:
        world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs["Color"].default_value = (0, 0, 0, 1)
    bg.inputs["Strength"].default_value = 0.0
    return scene


def _base_scene():
    scene = _empty_black_scene(WIDTH, HEIGHT)

    floor = _diffuse_material("Floor", FLOOR_COLOUR)
    box_a = _diffuse_material("BoxA", BOX_A_COLOUR)
    box_b = _diffuse_material("BoxB", BOX_B_COLOUR)
    s = 5.0
    _mesh_object(scene, "Floor", [(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)], [(0, 1, 2, 3)], floor)
    v, f = _open_box(0.8, 0.8, 0.8)
    _mesh_object(scene, "BoxA", v, f, box_a, location=(-0.6, 0.3, 0.0), rotation_z=math.radians(20))
    v, f = _open_box(0.5, 0.5, 1.2)
    _mesh_object(scene, "BoxB", v, f, box_b, location=(0.9, -0.5, 0.0), rotation_z=math.radians(-15))

    cam = bpy.data.cameras.new("Camera")
    cam.lens_unit = "FOV"
    cam.angle = math.radians(50.0)
    cam.sensor_fit = "AUTO"
    cam.clip_start = 0.05
    cam.clip_end = 100.0
    cam_ob = bpy.data.objects.new("Camera", cam)
    cam_ob.location = (0.0, -5.0, 3.6)
    scene.collection.objects.link(cam_ob)
    _aim(cam_ob, (0.0, 0.0, 0.3))
    scene.camera = cam_ob
    return scene


def _add_points(scene):
    _light(scene, "PointWarm", "POINT", (-2.0, -1.0, 2.5), 150.0, colour=(1.0, 0.9, 0.8), shadow_soft_size=0.0)
    _light(scene, "PointExposure", "POINT", (2.0, 1.5, 1.8), 60.0, colour=(0.6, 0.8, 1.0),
           shadow_soft_size=0.0, exposure=1.0)
    _light(scene, "PointTemperature", "POINT", (0.3, -1.8, 3.0), 80.0, shadow_soft_size=0.0,
           use_temperature=True, temperature=4000.0)


def _add_spots(scene):
    _light(scene, "SpotNarrow", "SPOT", (-2.5, -2.0, 3.5), 300.0, target=(-0.6, 0.3, 0.4),
           shadow_soft_size=0.0, spot_size=math.radians(40), spot_blend=0.2)
    _light(scene, "SpotHard", "SPOT", (2.5, -1.0, 3.0), 200.0, target=(0.9, -0.5, 0.0), colour=(1.0, 0.85, 0.6),
           shadow_soft_size=0.0, spot_size=math.radians(60), spot_blend=0.0)
    _light(scene, "SpotSoft", "SPOT", (0.0, 2.5, 2.5), 250.0, target=(0.0, 0.0, 0.0), colour=(0.7, 0.8, 1.0),
           shadow_soft_size=0.0, spot_size=math.radians(80), spot_blend=1.0, exposure=-0.5)


def _add_areas(scene):
    a = _light(scene, "AreaRect", "AREA", (-1.5, -0.5, 2.6), 200.0, target=(-0.3, 0.0, 0.0),
               shape="RECTANGLE", size=0.6, size_y=0.4)
    a.scale = (1.5, 1.0, 1.0)  # world size 0.9 x 0.4 m: Cycles scales the sizes
    _light(scene, "AreaDisk", "AREA", (1.8, 1.0, 2.2), 120.0, target=(0.5, 0.0, 0.0), colour=(0.6, 0.8, 1.0),
           shape="DISK", size=0.6)
    _light(scene, "AreaEllipse", "AREA", (0.5, -2.0, 2.0), 30.0, target=(0.5, -0.5, 0.0), colour=(1.0, 0.8, 0.6),
           shape="ELLIPSE", size=0.8, size_y=0.4, normalize=False)
    _light(scene, "AreaSquare", "AREA", (-0.2, 1.9, 1.7), 60.0, target=(0.0, 0.0, 0.2),
           shape="SQUARE", size=0.4, use_temperature=True, temperature=5000.0)


def _add_suns(scene):
    s1 = _light(scene, "SunSharp", "SUN", (0, 0, 5), 2.0, angle=0.0)
    s1.rotation_euler = (math.radians(35), 0.0, math.radians(30))
    s2 = _light(scene, "SunSoft", "SUN", (0, 0, 5), 1.5, colour=(1.0, 0.8, 0.6), angle=math.radians(8))
    s2.rotation_euler = (math.radians(50), 0.0, math.radians(-60))


def _add_world(scene):
    bg = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs["Color"].default_value = (0.4, 0.5, 0.7, 1.0)
    bg.inputs["Strength"].default_value = 1.5


def build_scene(kind: str):
    """A fresh bpy state holding the matched scene of one light kind."""
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = _base_scene()
    {"point": _add_points, "spot": _add_spots, "area": _add_areas, "sun": _add_suns,
     "world": _add_world}[kind](scene)
    bpy.context.view_layer.update()
    return scene


def cycles_settings(scene, samples: int, seed: int = 1, threads: int = 2):
    """Direct light only, pixel-centre sampling (Gaussian 0.01 px), no
    denoising / adaptive sampling / persistent data, CPU, fixed seed."""
    return _cycles_settings(scene, samples, seed, threads)


# --------------------------------------------------------------------------
# Cornell-like closed room with indirect light (issue 4)
# --------------------------------------------------------------------------
# The same room as lightcuts_core.testscenes.cornell_box: x, y, z in [0, 2] m,
# red wall x = 0, green wall x = 2, everything else white (Cornell's measured
# albedos), two closed white boxes sunk 1 cm into the floor, a 0.5 m square
# area light facing down 1 cm below the ceiling of radiance 12 W/(sr m^2),
# i.e. power P = L A pi. The front wall (y = 0) closes the room behind the
# camera. Rendered by Cycles with diffuse bounces (cycles_settings_bounces).
# Light Paths > Transparent is Blender's default 8, set on the scene, so the
# reference and the engine's render read the same value: Cycles counts each
# light a bounce ray hits as a transparent bounce and at 0 the area light's
# shape would absorb the bounces that reach it from below (the ceiling above
# it unlit through it), while the engine's VPLs pass every light.
CORNELL_WIDTH, CORNELL_HEIGHT = 96, 72
CORNELL_MATERIALS = {"white": (0.725, 0.71, 0.68), "red": (0.63, 0.065, 0.05), "green": (0.14, 0.45, 0.091)}
CORNELL_SINK = 0.01
CORNELL_BOXES = (((0.35, 0.45, -CORNELL_SINK), (0.95, 1.05, 0.6)),     # short box
                 ((1.05, 0.90, -CORNELL_SINK), (1.65, 1.50, 1.2)))     # tall box
CORNELL_LIGHT = dict(center=(1.0, 1.0, 1.99), size=0.5, radiance=12.0)
CORNELL_BOUNCES = 4
CORNELL_TRANSPARENT_BOUNCES = 8      # Blender's default Light Paths > Transparent


def _closed_box(lo, hi, inward=False):
    """An axis-aligned box lo..hi with all six faces (vertices, faces),
    face normals outwards (inward=True: towards the centre)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
         (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    # outward-facing quads: -z, +z, -y, +x, +y, -x
    f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    if inward:
        f = [tuple(reversed(q)) for q in f]
    return v, f


def build_cornell(width=CORNELL_WIDTH, height=CORNELL_HEIGHT):
    """A fresh bpy state holding the Cornell room (Diffuse BSDF roughness 0,
    black world, the area light invisible to the camera)."""
    scene = _empty_black_scene(width, height)

    mats = {name: _diffuse_material(f"Cornell_{name}", colour) for name, colour in CORNELL_MATERIALS.items()}
    # the shell: one mesh, faces towards the inside; slots white, red, green
    v, f = _closed_box((0.0, 0.0, 0.0), (2.0, 2.0, 2.0), inward=True)
    me = bpy.data.meshes.new("Room")
    me.from_pydata(v, [], f)
    me.validate()
    for name in ("white", "red", "green"):
        me.materials.append(mats[name])
    # face order of _closed_box: -z, +z, -y, +x, +y, -x
    me.polygons.foreach_set("material_index", [0, 0, 0, 2, 0, 1])
    me.update()
    room = bpy.data.objects.new("Room", me)
    scene.collection.objects.link(room)
    for k, (lo, hi) in enumerate(CORNELL_BOXES):
        v, f = _closed_box(lo, hi)
        _mesh_object(scene, f"CornellBox{k}", v, f, mats["white"])

    cam = bpy.data.cameras.new("Camera")
    cam.lens_unit = "FOV"
    cam.angle = math.radians(60.0)
    cam.sensor_fit = "AUTO"
    cam.clip_start = 0.01
    cam.clip_end = 100.0
    cam_ob = bpy.data.objects.new("Camera", cam)
    cam_ob.location = (1.0, 0.1, 1.0)
    scene.collection.objects.link(cam_ob)
    _aim(cam_ob, (1.0, 2.0, 1.0))
    scene.camera = cam_ob

    c = CORNELL_LIGHT
    power = c["radiance"] * c["size"] ** 2 * math.pi      # P = L A pi (Cycles' area convention)
    # the default area light faces -Z (down); out of the camera's view anyway
    _light(scene, "CornellLight", "AREA", c["center"], power, shape="SQUARE", size=c["size"])
    scene.cycles.transparent_max_bounces = CORNELL_TRANSPARENT_BOUNCES   # read by the engine too
    bpy.context.view_layer.update()
    return scene


def cycles_settings_bounces(scene, samples: int, seed: int = 1, threads: int = 2,
                            diffuse_bounces: int = CORNELL_BOUNCES):
    """cycles_settings with ``diffuse_bounces`` diffuse bounces after the
    camera hit (max_bounces the same; glossy, transmission, volume 0) and
    the scene's own Light Paths > Transparent (build_cornell's
    CORNELL_TRANSPARENT_BOUNCES), as the Lightcuts engine reads it."""
    transparent = int(scene.cycles.transparent_max_bounces)
    return _cycles_settings(scene, samples, seed, threads, diffuse_bounces=diffuse_bounces,
                            transparent_bounces=transparent)
