"""Matched scenes of the Light Path node (issue 13: nothing unsupported is
silent), built in code with bpy and rendered by Cycles once
(tests/data/make_light_path_refs.py) and by the Lightcuts engine
(tests/addon/test_light_path_cycles.py). Cycles' meaning of each output
where a material is evaluated: docs/MATERIALS.md, "Light Path: the ray
kinds" (lightcuts_core/path_state.py).

The specular matched scenes' surroundings (tests/addon/specular_scenes.py:
the floor, two open boxes, a back wall, a point and an area light, a black
world), 80 x 60 pixels, direct light plus specular bounces, no diffuse
bounces (specular_scenes.cycles_settings_specular).

Kinds:
- ``camera_emitter``: a sign before the boxes, Mix Shader (Fac = Is Camera
  Ray) of Transparent and an Emission of strength 4: the camera sees it
  glow; it lights nothing (a mesh light's emission is evaluated with
  PATH_RAY_EMISSION: Transparent) and casts no shadow (PATH_RAY_SHADOW).
- ``shadow_transparent``: the leaf card of specular_scenes, a Mix Shader
  (Fac = Is Shadow Ray) of a Diffuse BSDF and Transparent: seen, no shadow.
- ``mirror_hidden``: specular_scenes' mirror; box A a Mix (Fac = Is Camera
  Ray) of Transparent and its Diffuse (seen by the camera only: absent in
  the mirror, no shadow), box B a Mix (Fac = Is Glossy Ray) of its Diffuse
  and Transparent (absent in the mirror, casts its shadow).
- ``depth_colours``: the mirror; the floor and both boxes a Diffuse BSDF whose colour is
  (0.15 + 0.6 Ray Depth, 0.75 - 0.6 Glossy Depth, 0.25 + 0.25 Ray Depth):
  one colour seen directly (depths 0), another in the mirror (depths 1).
"""

from __future__ import annotations

import bpy

import matched_scenes as ms
import specular_scenes as ss

KINDS = ("camera_emitter", "shadow_transparent", "mirror_hidden", "depth_colours")
WIDTH, HEIGHT = ss.WIDTH, ss.HEIGHT
cycles_settings = ss.cycles_settings_specular


def _mix_by_light_path(name, output, first, second):
    """A material: Mix Shader (Fac = Light Path ``output``) of the shader
    nodes ``first`` (Fac 0) and ``second`` (Fac 1), each (bl_idname, inputs)."""
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != "ShaderNodeOutputMaterial":
            nt.nodes.remove(node)
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    mix = nt.nodes.new("ShaderNodeMixShader")
    path = nt.nodes.new("ShaderNodeLightPath")
    nt.links.new(path.outputs[output], mix.inputs["Fac"])
    for slot, (kind, inputs) in ((1, first), (2, second)):
        node = nt.nodes.new(kind)
        for key, value in inputs.items():
            node.inputs[key].default_value = (*value, 1.0) if isinstance(value, tuple) and len(value) == 3 \
                else value
        nt.links.new(node.outputs[0], mix.inputs[slot])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    return mat


def _depth_material(name):
    """A Diffuse BSDF of colour (0.15 + 0.6 Ray Depth, 0.75 - 0.6 Glossy
    Depth, 0.25 + 0.25 Ray Depth) (Math and Combine Color nodes)."""
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != "ShaderNodeOutputMaterial":
            nt.nodes.remove(node)
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    path = nt.nodes.new("ShaderNodeLightPath")
    combine = nt.nodes.new("ShaderNodeCombineColor")
    for channel, (output, scale, offset) in enumerate((("Ray Depth", 0.6, 0.15), ("Glossy Depth", -0.6, 0.75),
                                                       ("Ray Depth", 0.25, 0.25))):
        madd = nt.nodes.new("ShaderNodeMath")
        madd.operation = "MULTIPLY_ADD"
        nt.links.new(path.outputs[output], madd.inputs[0])
        madd.inputs[1].default_value = scale
        madd.inputs[2].default_value = offset
        nt.links.new(madd.outputs[0], combine.inputs[channel])
    diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(combine.outputs[0], diffuse.inputs["Color"])
    nt.links.new(diffuse.outputs[0], out.inputs["Surface"])
    return mat


def build_scene(kind: str):
    """A fresh bpy state holding the Light Path matched scene of ``kind``."""
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = ss.build_scene("mirror" if kind in ("mirror_hidden", "depth_colours") else "leaf")
    if kind == "camera_emitter":
        bpy.data.objects.remove(bpy.data.objects["LeafCard"])
    if kind == "camera_emitter":
        sign = _mix_by_light_path("CameraSign", "Is Camera Ray", ("ShaderNodeBsdfTransparent", {}),
                                  ("ShaderNodeEmission", {"Color": (0.9, 0.6, 0.3), "Strength": 4.0}))
        ss._quad(scene, "Sign", [(-0.4, -0.6, 0.3), (0.5, -0.6, 0.3), (0.5, -0.6, 1.2), (-0.4, -0.6, 1.2)], sign)
    elif kind == "shadow_transparent":
        card = _mix_by_light_path("ShadowlessCard", "Is Shadow Ray",
                                  ("ShaderNodeBsdfDiffuse", {"Color": (0.2, 0.6, 0.15)}),
                                  ("ShaderNodeBsdfTransparent", {}))
        bpy.data.objects["LeafCard"].data.materials[0] = card
    elif kind == "mirror_hidden":
        box_a = _mix_by_light_path("CameraOnlyBox", "Is Camera Ray", ("ShaderNodeBsdfTransparent", {}),
                                   ("ShaderNodeBsdfDiffuse", {"Color": ms.BOX_A_COLOUR}))
        box_b = _mix_by_light_path("NoGlossyBox", "Is Glossy Ray",
                                   ("ShaderNodeBsdfDiffuse", {"Color": ms.BOX_B_COLOUR}),
                                   ("ShaderNodeBsdfTransparent", {}))
        bpy.data.objects["BoxA"].data.materials[0] = box_a
        bpy.data.objects["BoxB"].data.materials[0] = box_b
    elif kind == "depth_colours":
        for name in ("Floor", "BoxA", "BoxB"):
            bpy.data.objects[name].data.materials[0] = _depth_material(f"Depth{name}")
    bpy.context.view_layer.update()
    ss.set_bounces(scene)
    return scene
