"""Matched depth-of-field scenes (tests/addon/test_dof_cycles.py): the
point-light scene of tests/addon/matched_scenes.py at 128 x 96 with the
camera's Depth of Field on, at two apertures.

- ``wide``: f/0.05 (aperture radius 0.39 m with the 38.6 mm lens), focus
  object BoxA, a round aperture: up to ~4 px of blur on the floor.
- ``blades``: f/0.2 (radius 0.097 m), Focus Distance 4.5 m, 5 blades
  rotated 20 deg: the boxes and the far floor out of focus by 1-2 px.
"""

from __future__ import annotations

import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))

import matched_scenes  # noqa: E402

KINDS = ("wide", "blades")
WIDTH, HEIGHT = 128, 96


def build_dof_scene(kind: str):
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = matched_scenes.build_scene("point")
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    dof = scene.camera.data.dof
    dof.use_dof = True
    if kind == "wide":
        dof.aperture_fstop = 0.05
        dof.focus_object = bpy.data.objects["BoxA"]
    else:
        dof.aperture_fstop = 0.2
        dof.focus_distance = 4.5
        dof.aperture_blades = 5
        dof.aperture_rotation = math.radians(20)
    bpy.context.view_layer.update()
    return scene
