"""Matched scenes for light node trees (tests/addon/test_light_nodes.py):
the point-light scene of tests/addon/matched_scenes.py with node trees on
two of its lights.

"nodes": PointWarm (colour (1, 0.9, 0.8), 150 W) emits through an Emission
of Strength 3 whose Color is a Blackbody node at 3000 K; PointExposure's
Emission takes its Color from an RGB node (0.3, 0.6, 1.0) mixed (Multiply,
factor 1) with white and its Strength from a Math node (0.5 x 4 = 2).
PointTemperature keeps the default tree (Emission white, strength 1).
"""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))

import matched_scenes  # noqa: E402

NAMES = ("nodes",)
BLACKBODY_K = 3000.0
STRENGTH = 3.0


def _emission(light):
    light.use_nodes = True
    tree = light.node_tree
    return tree, next(n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission")


def add_node_trees():
    tree, em = _emission(bpy.data.objects["PointWarm"].data)
    bb = tree.nodes.new("ShaderNodeBlackbody")
    bb.inputs["Temperature"].default_value = BLACKBODY_K
    tree.links.new(bb.outputs["Color"], em.inputs["Color"])
    em.inputs["Strength"].default_value = STRENGTH

    tree, em = _emission(bpy.data.objects["PointExposure"].data)
    rgb = tree.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = (0.3, 0.6, 1.0, 1.0)
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.blend_type = "MULTIPLY"
    mix.inputs["Factor"].default_value = 1.0
    a = next(i for i in mix.inputs if i.name == "A" and i.type == "RGBA")
    b = next(i for i in mix.inputs if i.name == "B" and i.type == "RGBA")
    b.default_value = (1.0, 1.0, 1.0, 1.0)
    tree.links.new(rgb.outputs[0], a)
    out = next(o for o in mix.outputs if o.type == "RGBA")
    tree.links.new(out, em.inputs["Color"])
    math_node = tree.nodes.new("ShaderNodeMath")
    math_node.operation = "MULTIPLY"
    math_node.inputs[0].default_value = 0.5
    math_node.inputs[1].default_value = 4.0
    tree.links.new(math_node.outputs[0], em.inputs["Strength"])

    _emission(bpy.data.objects["PointTemperature"].data)


def build(name: str = "nodes"):
    if name not in NAMES:
        raise ValueError(f"name: expected one of {NAMES}, got {name!r}")
    scene = matched_scenes.build_scene("point")
    add_node_trees()
    bpy.context.view_layer.update()
    return scene
