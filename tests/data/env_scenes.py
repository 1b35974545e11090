"""Matched environment-map scenes (shared by tests/data/make_env_refs.py and
tests/addon/test_world_env.py): the matched scene of
tests/addon/matched_scenes.py (floor + two open boxes, 64 x 48 px) under a
World whose Background Color is an Environment Texture of an image built
here in code (float, packed, deterministic).

- ``"constant"``: a 128 x 64 map of the constant colour of matched_scenes'
  "world" kind (0.4, 0.5, 0.7) x strength 1.5: it must render as Cycles'
  uniform world, tests/data/cycles_world.exr.
- ``"bright"``: a 128 x 64 map: a dim sky (bluish, brighter to the zenith, a
  dark brown ground) and one bright warm Gaussian blob (sigma 1.2 px) at
  elevation ``SUN_ELEVATION``; through a Texture Coordinate (Generated) ->
  Mapping (POINT, rotation Z = ``MAPPING_Z``) so that the blob's world
  azimuth is ``SUN_AZIMUTH`` (from the front right of the camera, which
  looks along +Y). Reference: tests/data/env_bright.exr.

``sun_direction()`` is the blob's world direction (unit, towards the light).
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import bpy  # noqa: E402

import matched_scenes  # noqa: E402

KINDS = ("constant", "bright", "sky_preetham", "sky_multiple", "light_path", "gradient", "sky_multiple_sun")
# the node-graph worlds (addon/export/world.py _graph_map): a Preetham and a
# Multiple Scattering Sky Texture (no sun disc), a Mix of two colours by
# Light Path's Is Camera Ray (one colour seen, the other lighting), a
# Gradient Texture of the Generated coordinates (= the direction)
GRAPH_KINDS = ("sky_preetham", "sky_multiple", "light_path", "gradient", "sky_multiple_sun")
SKY_SUN = (0.35, -0.5, 0.79)
SEEN, LIGHTING = (1.0, 0.5, 0.1), (0.1, 0.2, 0.8)
MAP_W, MAP_H = 128, 64
CONSTANT = (0.4, 0.5, 0.7)
CONSTANT_STRENGTH = 1.5
SUN_AZIMUTH = math.radians(-30.0)      # world azimuth of the light (atan2(y, x))
SUN_ELEVATION = math.radians(35.0)
MAPPING_Z = math.radians(60.0)         # Mapping POINT rotation about Z
SUN_PEAK = (160.0, 140.0, 110.0)
SUN_SIGMA_PX = 1.2


def sun_direction():
    ce = math.cos(SUN_ELEVATION)
    return np.array([ce * math.cos(SUN_AZIMUTH), ce * math.sin(SUN_AZIMUTH), math.sin(SUN_ELEVATION)])


def bright_map():
    """(H, W, 3) float32, row 0 at the top (the core's convention)."""
    h, w = MAP_H, MAP_W
    rows, cols = np.mgrid[0:h, 0:w]
    v = 1.0 - (rows + 0.5) / h                     # row 0 = top = v 1
    u = (cols + 0.5) / w
    elev = math.pi * (v - 0.5)
    sky = np.where(elev[..., None] > 0,
                   np.array([0.03, 0.045, 0.08]) * (0.6 + 0.8 * np.sin(np.maximum(elev, 0)))[..., None],
                   np.array([0.02, 0.015, 0.01]))
    # the blob's map direction: lookup = Rz(MAPPING_Z) @ world direction (POINT)
    az_map = SUN_AZIMUTH + MAPPING_Z
    u0 = 0.5 - az_map / (2 * math.pi)
    v0 = 0.5 + SUN_ELEVATION / math.pi
    du = (u - u0 + 0.5) % 1.0 - 0.5
    dist2 = (du * w) ** 2 + ((v - v0) * h) ** 2
    blob = np.exp(-0.5 * dist2 / SUN_SIGMA_PX ** 2)[..., None] * np.array(SUN_PEAK)
    return (sky + blob).astype(np.float32)


def _blender_image(name, rgb):
    """A packed float image of an (H, W, 3) row-0-top array."""
    h, w = rgb.shape[:2]
    image = bpy.data.images.new(name, w, h, float_buffer=True, alpha=True)
    rgba = np.concatenate([rgb[::-1], np.ones((h, w, 1), np.float32)], axis=-1)
    image.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    image.pack()
    return image


def build_env_scene(kind: str):
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = matched_scenes.build_scene("world")
    tree = scene.world.node_tree
    bg = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground")
    if kind in GRAPH_KINDS:
        _graph_world(kind, tree, bg)
        bpy.context.view_layer.update()
        return scene
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.name = "EnvMap"
    if kind == "constant":
        env.image = _blender_image("env_constant", np.broadcast_to(
            np.array(CONSTANT, np.float32), (MAP_H, MAP_W, 3)).copy())
        bg.inputs["Strength"].default_value = CONSTANT_STRENGTH
    else:
        env.image = _blender_image("env_bright", bright_map())
        bg.inputs["Strength"].default_value = 1.0
        coords = tree.nodes.new("ShaderNodeTexCoord")
        mapping = tree.nodes.new("ShaderNodeMapping")
        mapping.vector_type = "POINT"
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, MAPPING_Z)
        tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
        tree.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)   # unused once linked
    tree.links.new(env.outputs["Color"], bg.inputs["Color"])
    bpy.context.view_layer.update()
    return scene


def _graph_world(kind, tree, bg):
    bg.inputs["Strength"].default_value = 1.0
    if kind.startswith("sky_"):
        sky = tree.nodes.new("ShaderNodeTexSky")
        sky.name = "Sky"
        sky.sky_type = "PREETHAM" if kind == "sky_preetham" else "MULTIPLE_SCATTERING"
        if kind == "sky_multiple_sun":      # Blender's defaults: the sun disc on
            bg.inputs["Strength"].default_value = 0.2
            sky.sun_elevation = math.radians(30.0)
            sky.sun_rotation = math.radians(40.0)
            tree.links.new(sky.outputs["Color"], bg.inputs["Color"])
            return
        if kind == "sky_preetham":
            sky.sun_direction = SKY_SUN
            sky.turbidity = 3.0
        else:
            sky.sun_disc = False
            sky.sun_elevation = math.radians(30.0)
            bg.inputs["Strength"].default_value = 0.2
        tree.links.new(sky.outputs["Color"], bg.inputs["Color"])
    elif kind == "light_path":
        path = tree.nodes.new("ShaderNodeLightPath")
        mix = tree.nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        sockets = {s.identifier: s for s in mix.inputs}
        sockets["A_Color"].default_value = (*LIGHTING, 1.0)
        sockets["B_Color"].default_value = (*SEEN, 1.0)
        tree.links.new(path.outputs["Is Camera Ray"], sockets["Factor_Float"])
        tree.links.new(mix.outputs["Result"], bg.inputs["Color"])
    else:
        coords = tree.nodes.new("ShaderNodeTexCoord")
        grad = tree.nodes.new("ShaderNodeTexGradient")
        grad.gradient_type = "QUADRATIC"
        tree.links.new(coords.outputs["Generated"], grad.inputs["Vector"])
        tree.links.new(grad.outputs["Color"], bg.inputs["Color"])
