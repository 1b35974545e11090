"""The matched scenes of the Glossy BSDF's own distributions (issue 13):
specular_scenes.py's ``glossy_floor`` (a Glossy BSDF floor reflecting a lit
red wall, the point light and the area light; direct light plus specular
and glossy bounces) with the floor's distribution and roughness set, as
tools/bench/bench_glossy_distribution.py sets them. Their converged Cycles
references are tests/data/cycles_dist_<distribution>_<roughness x 10>.exr
(tests/data/make_distribution_refs.py)."""

from __future__ import annotations

import bpy

import specular_scenes

# (distribution, roughness) of the matched cases: the Glossy BSDF's, and
# "METALLIC_BECKMANN" a Metallic BSDF floor (Beckmann, its F82-tint Fresnel)
CASES = (("BECKMANN", 0.3), ("BECKMANN", 0.6), ("ASHIKHMIN_SHIRLEY", 0.3), ("ASHIKHMIN_SHIRLEY", 0.6),
         ("METALLIC_BECKMANN", 0.45))


def reference_name(distribution: str, rough: float) -> str:
    return f"cycles_dist_{distribution.lower()}_{round(10 * rough)}.exr"


def build_scene(distribution: str, rough: float):
    """The glossy_floor scene with its floor's Glossy BSDF of ``distribution``
    and Roughness ``rough`` ("METALLIC_BECKMANN": a Metallic BSDF of Base
    Color (0.9, 0.6, 0.3), Edge Tint (0.7, 0.8, 1.0), Beckmann, instead)."""
    scene = specular_scenes.build_scene("glossy_floor")
    nt = bpy.data.materials["GlossyFloor"].node_tree
    node = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfAnisotropic")
    if distribution == "METALLIC_BECKMANN":
        out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
        nt.nodes.remove(node)
        node = nt.nodes.new("ShaderNodeBsdfMetallic")
        node.inputs["Base Color"].default_value = (0.9, 0.6, 0.3, 1.0)
        node.inputs["Edge Tint"].default_value = (0.7, 0.8, 1.0, 1.0)
        nt.links.new(node.outputs[0], out.inputs["Surface"])
        distribution = "BECKMANN"
    node.distribution = distribution
    node.inputs["Roughness"].default_value = rough
    return scene
