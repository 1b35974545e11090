"""The sphere-light matched scene (tests/addon/test_sphere_light.py): the
point-light scene of tests/addon/matched_scenes.py with PointWarm given a
radius of 0.3 m and Soft Falloff off (a Lambertian sphere, as Cycles
renders it), moved near BoxA (to (-1.4, -0.4, 1.2)) so that its soft
shadow and near field show; the other two lights points.

build_sphere_scene(soft=True): the same with Soft Falloff on (Blender's
default: a disk facing the shaded point). build_spot_sphere_scene(): the
spot matched scene with SpotNarrow of radius 0.25 m (Soft Falloff on) and
SpotHard of radius 0.2 m (Soft Falloff off: a sphere with the cone)."""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))

import matched_scenes  # noqa: E402

RADIUS = 0.3


SPOT_RADII = {"SpotNarrow": (0.25, True), "SpotHard": (0.2, False)}   # (radius, Soft Falloff)
HORIZON_CENTRE = (0.0, -1.4, 0.1)    # build_sphere_horizon_scene: 0.1 m above the floor, r = RADIUS


def build_sphere_scene(soft: bool = False):
    scene = matched_scenes.build_scene("point")
    ob = bpy.data.objects["PointWarm"]
    ob.location = (-1.4, -0.4, 1.2)
    light = ob.data
    light.shadow_soft_size = RADIUS
    light.use_soft_falloff = bool(soft)
    bpy.context.view_layer.update()
    return scene


def build_spot_sphere_scene():
    scene = matched_scenes.build_scene("spot")
    for name, (radius, soft) in SPOT_RADII.items():
        light = bpy.data.objects[name].data
        light.shadow_soft_size = radius
        light.use_soft_falloff = soft
    bpy.context.view_layer.update()
    return scene


def build_sphere_horizon_scene():
    """PointWarm alone (the other two points removed) with Soft Falloff, r =
    0.3 m, its centre at HORIZON_CENTRE, 0.1 m above the floor in front of
    the boxes: the sphere crosses the floor, so for every floor point part
    of it is below the tangent plane (the horizon case of
    lightcuts_core.sphere_lights.horizon_factor). Floor points within r of
    the centre are inside the sphere (Cycles' disk lights them; the engine's
    oriented lights all face away from them and stand for the disk's points
    there: sphere_lights.inside_disk)."""
    scene = build_sphere_scene(soft=True)
    for name in ("PointExposure", "PointTemperature"):
        bpy.data.objects.remove(bpy.data.objects[name], do_unlink=True)
    bpy.data.objects["PointWarm"].location = HORIZON_CENTRE
    bpy.context.view_layer.update()
    return scene


SPOT_HORIZON_CENTRE = (0.0, -1.4, 0.25)   # build_spot_horizon_scene: 0.25 m above the floor, r = RADIUS
SPOT_HORIZON_TARGET = (0.0, 1.0, 0.1)     # aimed along the floor, between the boxes


def build_spot_horizon_scene():
    """SpotSoft alone (the other two spots removed: 80 deg, blend 1) with
    Soft Falloff, r = RADIUS, its centre at SPOT_HORIZON_CENTRE (0.25 m up:
    the sphere straddles every floor point's horizon and crosses the floor)
    and aimed along the floor at SPOT_HORIZON_TARGET: Soft Falloff's horizon
    case (sphere_lights.horizon_factor) times the spot's cone."""
    import mathutils
    scene = matched_scenes.build_scene("spot")
    for name in ("SpotNarrow", "SpotHard"):
        bpy.data.objects.remove(bpy.data.objects[name], do_unlink=True)
    ob = bpy.data.objects["SpotSoft"]
    ob.location = SPOT_HORIZON_CENTRE
    direction = mathutils.Vector(SPOT_HORIZON_TARGET) - mathutils.Vector(SPOT_HORIZON_CENTRE)
    ob.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    ob.data.shadow_soft_size = RADIUS
    ob.data.use_soft_falloff = True
    bpy.context.view_layer.update()
    return scene
