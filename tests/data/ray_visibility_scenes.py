"""The matched scenes of object Ray Visibility > Glossy / Transmission
(tests/addon/test_ray_visibility_cycles.py), from tests/addon/specular_scenes.py:

- ``mirror_glossy``: the ``mirror`` scene with BoxA's Ray Visibility >
  Glossy off (the mirror shows no BoxA; the camera sees it, its shadow stays);
- ``pane_transmission``: the ``glass_pane`` scene with BoxB's Ray
  Visibility > Transmission off (seen through the pane it is gone; its
  reflection in the pane and its shadow stay).

``build(name)`` resets bpy; ``BASE[name]`` is the specular kind it starts from.
"""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", "addon"), os.path.join(HERE, "..", "..")]

import specular_scenes  # noqa: E402

BASE = {"mirror_glossy": "mirror", "pane_transmission": "glass_pane"}
NAMES = tuple(BASE)


def build(name: str):
    if name not in BASE:
        raise ValueError(f"name: expected one of {NAMES}, got {name!r}")
    scene = specular_scenes.build_scene(BASE[name])
    if name == "mirror_glossy":
        bpy.data.objects["BoxA"].visible_glossy = False
    else:
        bpy.data.objects["BoxB"].visible_transmission = False
    return scene
