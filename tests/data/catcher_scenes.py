"""The matched scene of the shadow-catcher tests (tests/addon/test_shadow_catcher_cycles.py):
the point-light scene of tests/addon/matched_scenes.py (a floor, BoxA,
BoxB under PointWarm, PointExposure, PointTemperature) with the Floor a
shadow catcher (Object > Visibility > Shadow Catcher) and the film
transparent: Cycles' Combined then holds the boxes over a transparent
background, the floor's shadows as alpha.

``build(pass_on=False, opaque=False)`` resets bpy; ``pass_on``: the view
layer's Shadow Catcher pass on (Cycles then writes the boxes alone in
Combined and the shadows' ratio in the Shadow Catcher pass); ``opaque``:
the film opaque under a blue-grey world (0.3, 0.4, 0.5) that lights the
scene too (Cycles then writes the world behind the catcher darkened by
its shadows).
"""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))

import matched_scenes  # noqa: E402


WORLD = (0.3, 0.4, 0.5)


def build(pass_on: bool = False, opaque: bool = False):
    scene = matched_scenes.build_scene("point")
    bpy.data.objects["Floor"].is_shadow_catcher = True
    scene.render.film_transparent = not opaque
    if opaque:
        bg = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
        bg.inputs["Color"].default_value = WORLD + (1.0,)
        bg.inputs["Strength"].default_value = 1.0
    if pass_on:
        bpy.context.view_layer.cycles.use_pass_shadow_catcher = True
    return scene
