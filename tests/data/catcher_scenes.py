"""The matched scene of the shadow-catcher tests (tests/addon/test_shadow_catcher_cycles.py):
the point-light scene of tests/addon/matched_scenes.py (a floor, BoxA,
BoxB under PointWarm, PointExposure, PointTemperature) with the Floor a
shadow catcher (Object > Visibility > Shadow Catcher) and the film
transparent: Cycles' Combined then holds the boxes over a transparent
background, the floor's shadows as alpha.

``build(pass_on=False)`` resets bpy; ``pass_on``: the view layer's Shadow
Catcher pass on (Cycles then writes the boxes alone in Combined and the
shadows' ratio in the Shadow Catcher pass).
"""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))

import matched_scenes  # noqa: E402


def build(pass_on: bool = False):
    scene = matched_scenes.build_scene("point")
    bpy.data.objects["Floor"].is_shadow_catcher = True
    scene.render.film_transparent = True
    if pass_on:
        bpy.context.view_layer.cycles.use_pass_shadow_catcher = True
    return scene
