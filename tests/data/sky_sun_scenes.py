"""Matched scenes of a Sky Texture's sun disc (issue 13: the disc as its own
light, addon/bake_world.py + lightcuts_core/sun_patch.py), shared by
tests/data/make_sky_sun_refs.py and tests/addon/test_sky_sun_cycles.py.

Every kind is lit by env_scenes' "sky_multiple_sun" world (a Multiple
Scattering Sky Texture, Blender's defaults: the sun disc on, 0.545 deg;
elevation 30 deg, rotation ``ROTATION``, Background strength 0.2):
- ``floor_half``: env_scenes' floor and boxes (Lambert) under the sky turned
  by half a texel of the 1,024 x 512 map (rotation 40.17 deg: the disc's
  centre between texel centres, the worst case of the map alone, -4.24%).
- ``seen``: a 1,400 mm telephoto looking at the sun (1.5 deg across 64
  pixels: the disc 23 pixels wide), no geometry in view: the sky and the
  limb-darkened disc as camera rays see them (the floor out of view).
- ``mirror``: the telephoto looking down at the sun's reflection in a
  mirror floor (a Glossy BSDF of roughness 0, colour 0.9).
- ``glossy``: a 200 mm lens (10 deg) looking at the sun's highlight on a
  Glossy BSDF floor of roughness 0.15 (GGX, colour 0.8).
Rendered by Cycles with direct light plus specular bounces
(specular_scenes.cycles_settings_specular), pixel-centre sampling.
"""

from __future__ import annotations

import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402

import env_scenes  # noqa: E402
import specular_scenes  # noqa: E402

KINDS = ("floor_half", "seen", "mirror", "glossy")
ROTATION = math.radians(40.0)
HALF_TEXEL = math.radians(0.17)
ELEVATION = math.radians(30.0)
WIDTH, HEIGHT = 64, 48


def sun_direction(rotation=ROTATION):
    """The unit direction towards the disc (bake_world.sun_disc's)."""
    ce = math.cos(ELEVATION)
    return Vector((ce * math.sin(rotation), ce * math.cos(rotation), math.sin(ELEVATION)))


def _camera(scene, direction, lens_mm):
    cam_ob = scene.camera
    cam_ob.data.lens_unit = "MILLIMETERS"
    cam_ob.data.sensor_fit = "HORIZONTAL"
    cam_ob.data.sensor_width = 36.0
    cam_ob.data.lens = lens_mm
    cam_ob.data.clip_end = 1000.0
    cam_ob.location = (0.0, 0.0, 1.0)
    cam_ob.rotation_euler = Vector(direction).to_track_quat("-Z", "Y").to_euler()


def build_scene(kind: str):
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = env_scenes.build_env_scene("sky_multiple_sun")
    sky = scene.world.node_tree.nodes["Sky"]
    if kind == "floor_half":
        sky.sun_rotation = ROTATION + HALF_TEXEL
    else:
        scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
        for name in ("BoxA", "BoxB"):
            bpy.data.objects.remove(bpy.data.objects[name])
        s = sun_direction()
        down = Vector((s.x, s.y, -s.z))
        if kind == "seen":
            _camera(scene, s, 1400.0)          # (the floor below, out of view)
        else:
            floor = bpy.data.objects["Floor"]
            floor.scale = (20.0, 20.0, 1.0)
            if kind == "mirror":
                mat = specular_scenes._material("Mirror", "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9),
                                                Roughness=0.0)
                _camera(scene, down, 1400.0)
            else:
                mat = specular_scenes._material("GlossyFloor", "ShaderNodeBsdfGlossy", Color=(0.8, 0.8, 0.8),
                                                Roughness=0.15)
                _camera(scene, down, 200.0)
            floor.data.materials[0] = mat
    specular_scenes.set_bounces(scene)
    bpy.context.view_layer.update()
    return scene


def cycles_settings(scene, samples: int, seed: int = 1, threads: int = 2):
    """specular_scenes.cycles_settings_specular (direct light, specular
    bounces, pixel-centre Gaussian 0.01 px)."""
    return specular_scenes.cycles_settings_specular(scene, samples, seed, threads)
