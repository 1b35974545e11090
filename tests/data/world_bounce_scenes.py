"""Matched scenes of a world graph that reads Light Path seen after a
specular bounce (addon/export/world.py BOUNCE_KINDS, Scene.world_env_bounce_*),
shared by tests/data/make_world_bounce_refs.py and
tests/addon/test_world_bounce_cycles.py.

env_scenes' floor and boxes with the floor a mirror (a Glossy BSDF of
roughness 0, colour 0.9) under a Mix of two colours by a Light Path output:
- ``camera_ray``: Is Camera Ray (env_scenes "light_path"): camera rays see
  orange (SEEN), the world lights blue (LIGHTING); Cycles' mirror rays are
  no camera rays: the mirror shows blue.
- ``glossy_ray``: Is Glossy Ray, blue where 0 and orange where 1: camera
  rays and the world's light blue, the mirror (a glossy, singular ray)
  orange.
Rendered by Cycles with direct light plus specular bounces
(specular_scenes.cycles_settings_specular), pixel-centre sampling.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import bpy  # noqa: E402

import env_scenes  # noqa: E402
import specular_scenes  # noqa: E402

KINDS = ("camera_ray", "glossy_ray")


def build_scene(kind: str):
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = env_scenes.build_env_scene("light_path")
    tree = scene.world.node_tree
    if kind == "glossy_ray":
        path = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeLightPath")
        mix = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeMix")
        sockets = {s.identifier: s for s in mix.inputs}
        tree.links.new(path.outputs["Is Glossy Ray"], sockets["Factor_Float"])
        sockets["A_Color"].default_value = (*env_scenes.LIGHTING, 1.0)
        sockets["B_Color"].default_value = (*env_scenes.SEEN, 1.0)
    mirror = specular_scenes._material("Mirror", "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9), Roughness=0.0)
    bpy.data.objects["Floor"].data.materials[0] = mirror
    specular_scenes.set_bounces(scene)
    bpy.context.view_layer.update()
    return scene


def cycles_settings(scene, samples: int, seed: int = 1, threads: int = 2):
    """specular_scenes.cycles_settings_specular (direct light, specular
    bounces, pixel-centre Gaussian 0.01 px)."""
    return specular_scenes.cycles_settings_specular(scene, samples, seed, threads)
