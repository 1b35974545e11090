"""Issue 13's "emissive textured screen seen directly and in the mirror":
specular_scenes' ``screen`` (an Emission screen and a mirror that shows it)
with the screen's Emission Color an image texture (texture_scenes'
checker image, sRGB, Closest) on its Generated coordinates (x across the
screen, z up it: the quad has no UV map) times a Checker Texture. The
reference: tests/data/cycles_textured_screen.exr (make_textured_screen_ref.py);
the test: tests/addon/test_textured_screen_cycles.py."""

from __future__ import annotations

import bpy

import specular_scenes
import texture_scenes as ts

WIDTH, HEIGHT = 80, 60
SAMPLES = 256


def build_scene():
    scene = specular_scenes.build_scene("screen")
    mat = bpy.data.materials["Screen"]
    nt = mat.node_tree
    emission = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeEmission")
    coords = nt.nodes.new("ShaderNodeTexCoord")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(coords.outputs["Generated"], sep.inputs[0])
    comb = nt.nodes.new("ShaderNodeCombineXYZ")
    nt.links.new(sep.outputs["X"], comb.inputs[0])
    nt.links.new(sep.outputs["Z"], comb.inputs[1])
    tex = ts._image_node(nt, ts.checker_image("Checker", False, n=6), "Closest", "REPEAT")
    nt.links.new(comb.outputs[0], tex.inputs["Vector"])
    checker = nt.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 3.0
    checker.inputs["Color1"].default_value = (1.0, 1.0, 1.0, 1.0)
    checker.inputs["Color2"].default_value = (0.4, 0.5, 0.6, 1.0)
    nt.links.new(coords.outputs["Generated"], checker.inputs["Vector"])
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.blend_type = "MULTIPLY"
    mix.inputs[0].default_value = 1.0
    nt.links.new(tex.outputs["Color"], mix.inputs[6])
    nt.links.new(checker.outputs["Color"], mix.inputs[7])
    nt.links.new(mix.outputs[2], emission.inputs["Color"])
    bpy.context.view_layer.update()
    return scene
