"""Matched motion-blur scenes (tests/addon/test_motion_cycles.py): the
point-light scene of tests/addon/matched_scenes.py at 96 x 72, rendered at
frame 2 with Render > Motion Blur on, every animation linear (so that
Cycles' 3 interpolated motion positions and Lightcuts' shutter times see
the same motion).

- ``object``: BoxA moves 1.2 m along +x between frames 1 and 3 (0.6 m per
  frame), the shutter 0.8 frames from the frame (position START); BoxB
  spins about z (60 deg per frame) with its Motion Blur off (Object >
  Visibility): held at the shutter's centre, as Cycles holds it.
- ``camera``: the camera moves 0.5 m along +x and turns 8 deg about z per
  frame, the shutter 1 frame centred on the frame (position CENTER); the
  objects stand still.
- ``deform``: BoxA deforms (a shape key moving its top 2.4 m along +x,
  its value 0 at frame 1 to 1 at frame 3: the top slides 1.2 m per
  frame), the shutter 1 frame ending at the frame (position END).
"""

from __future__ import annotations

import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))

import matched_scenes  # noqa: E402

KINDS = ("object", "camera", "deform")
WIDTH, HEIGHT = 96, 72
FRAME = 2


def _linear(ob):
    """Every keyframe of ob's action linear (Blender 5's layered actions
    keep their curves in channelbags); a shape key's: its Key's action."""
    owner = getattr(ob, "id_data", ob)
    action = owner.animation_data.action
    curves = list(getattr(action, "fcurves", ()) or ())
    for layer in getattr(action, "layers", ()):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", ()):
                curves += list(bag.fcurves)
    for fc in curves:
        for key in fc.keyframe_points:
            key.interpolation = "LINEAR"


def _animate(ob, path, values_by_frame):
    for frame, value in values_by_frame:
        setattr(ob, path, value)
        ob.keyframe_insert(path, frame=frame)
    _linear(ob)


def build_motion_scene(kind: str):
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = matched_scenes.build_scene("point")
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    scene.render.use_motion_blur = True
    if kind == "object":
        box_a, box_b = bpy.data.objects["BoxA"], bpy.data.objects["BoxB"]
        x, y, z = box_a.location
        _animate(box_a, "location", [(1, (x - 0.6, y, z)), (3, (x + 0.6, y, z))])
        rx, ry, rz = box_b.rotation_euler
        _animate(box_b, "rotation_euler", [(1, (rx, ry, rz - math.radians(60))), (3, (rx, ry, rz + math.radians(60)))])
        box_b.cycles.use_motion_blur = False
        scene.render.motion_blur_shutter = 0.8
        scene.render.motion_blur_position = "START"
    elif kind == "deform":
        box_a = bpy.data.objects["BoxA"]
        box_a.shape_key_add(name="Basis")
        key = box_a.shape_key_add(name="Lean")
        for i, v in enumerate(box_a.data.vertices):
            if v.co.z > 0.4:                    # the top face's corners
                key.data[i].co.x = v.co.x + 2.4
        _animate(key, "value", [(1, 0.0), (3, 1.0)])
        scene.render.motion_blur_shutter = 1.0
        scene.render.motion_blur_position = "END"
    else:
        cam = scene.camera
        x, y, z = cam.location
        _animate(cam, "location", [(1, (x - 0.5, y, z)), (3, (x + 0.5, y, z))])
        rx, ry, rz = cam.rotation_euler
        _animate(cam, "rotation_euler", [(1, (rx, ry, rz - math.radians(8))), (3, (rx, ry, rz + math.radians(8)))])
        scene.render.motion_blur_shutter = 1.0
        scene.render.motion_blur_position = "CENTER"
    scene.frame_set(FRAME)
    bpy.context.view_layer.update()
    return scene
