"""Light Paths > Caustics (addon/export/light_paths.py): the engine renders
as Cycles with Reflective and Refractive Caustics off (no path of it has a
glossy or transmission scattering after a diffuse one). With Indirect Light
on, each setting left on (Cycles' default) is named in a warning when a
material it concerns is used; off, or with Indirect Light off (no diffuse
bounce), no warning. Filter Glossy is honoured, on glass too (it turns
rough where a glossy ray sees it): no warning."""

import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import basic_scene, diffuse_material  # noqa: E402


def _warnings(scene):
    from lightcuts_addon.export.scene import export_scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return export_scene(depsgraph, scene.lightcuts).warnings


def _caustic(warnings):
    return [w for w in warnings if "Caustics" in w]


def _bsdf_material(name, box_kind, **inputs):
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != "ShaderNodeOutputMaterial":
            nt.nodes.remove(node)
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    node = nt.nodes.new({"glossy": "ShaderNodeBsdfGlossy", "glass": "ShaderNodeBsdfGlass",
                         "diffuse": "ShaderNodeBsdfDiffuse"}[box_kind])
    for key, value in inputs.items():
        node.inputs[key].default_value = value
    nt.links.new(node.outputs[0], out.inputs["Surface"])
    return mat


def _scene(empty_scene, box_kind, floor=None):
    """basic_scene with a diffuse floor (or ``floor``) and the box of a
    Glossy or Glass BSDF (or diffuse)."""
    ground, box = basic_scene(empty_scene)
    ground.data.materials.append(floor or diffuse_material("Ground"))
    box.data.materials.append(_bsdf_material("BoxMat", box_kind))
    return empty_scene


def test_reflective_caustics_named_with_indirect_light(empty_scene):
    scene = _scene(empty_scene, "glossy")
    scene.lightcuts.use_indirect = True
    found = _caustic(_warnings(scene))
    assert len(found) == 1 and "Reflective Caustics" in found[0] and "'BoxMat'" in found[0], found
    scene.cycles.caustics_reflective = False
    assert _caustic(_warnings(scene)) == []
    scene.cycles.caustics_reflective = True
    scene.lightcuts.use_indirect = False
    assert _caustic(_warnings(scene)) == []


def test_refractive_caustics_named_with_indirect_light(empty_scene):
    scene = _scene(empty_scene, "glass")
    scene.lightcuts.use_indirect = True
    scene.cycles.caustics_reflective = False
    found = _caustic(_warnings(scene))
    assert len(found) == 1 and "Refractive Caustics" in found[0] and "'BoxMat'" in found[0], found
    scene.cycles.caustics_refractive = False
    assert _caustic(_warnings(scene)) == []


def test_no_caustics_warning_without_glossy_or_transmitting_materials(empty_scene):
    scene = _scene(empty_scene, "diffuse")
    scene.lightcuts.use_indirect = True
    assert _caustic(_warnings(scene)) == []


def _filter(warnings):
    return [w for w in warnings if "Filter Glossy" in w]


def test_filter_glossy_on_glass_seen_in_a_rough_reflection_is_honoured(empty_scene):
    """(Glass seen in a rough reflection is blurred: no warning,
    tests/addon/test_filter_glossy_cycles.py matches it against Cycles.)"""
    scene = _scene(empty_scene, "glass", floor=_bsdf_material("RoughFloor", "glossy", Roughness=0.3))
    assert scene.cycles.blur_glossy == 1.0 and scene.lightcuts.glossy_samples > 0
    assert _filter(_warnings(scene)) == []


def test_filter_glossy_honoured_without_glass_or_rough_lobes(empty_scene):
    scene = _scene(empty_scene, "glossy", floor=_bsdf_material("RoughFloor", "glossy", Roughness=0.3))
    assert _filter(_warnings(scene)) == []          # (no glass: the blur is honoured)
    bpy.data.materials["RoughFloor"].node_tree.nodes["Glossy BSDF"].inputs["Roughness"].default_value = 0.0
    bpy.data.materials["BoxMat"].node_tree.nodes["Glossy BSDF"].inputs["Roughness"].default_value = 0.0
    glass = _bsdf_material("Pane", "glass")
    bpy.data.objects["Box"].data.materials[0] = glass
    assert _filter(_warnings(scene)) == []          # (no rough lobe: no glossy ray reaches the glass)


def _transparent(warnings):
    return [w for w in warnings if "Transparent" in w]


def test_transparent_zero_named_for_lights_bounces_can_hit(empty_scene):
    """Cycles counts a light hit by a bounce ray as a transparent bounce
    (kernel/integrator/shade_light.h): at Transparent 0 the light's shape
    stops the diffuse bounce, which the engine's VPLs pass; an area light
    and a point light of a radius are named, a point of radius 0 is not."""
    scene = _scene(empty_scene, "diffuse")
    scene.lightcuts.use_indirect = True
    scene.cycles.transparent_max_bounces = 0
    assert _transparent(_warnings(scene)) == []          # only the point light of radius 0
    area = bpy.data.objects.new("Panel", bpy.data.lights.new("Panel", 'AREA'))
    area.data.energy = 100.0
    area.location = (0.0, 0.0, 3.0)
    scene.collection.objects.link(area)
    found = _transparent(_warnings(scene))
    assert len(found) == 1 and "'Panel'" in found[0] and "Transparent 0" in found[0], found
    scene.cycles.transparent_max_bounces = 8             # Blender's default: lights are passed
    assert _transparent(_warnings(scene)) == []
    scene.cycles.transparent_max_bounces = 0
    scene.lightcuts.use_indirect = False                 # no diffuse bounce
    assert _transparent(_warnings(scene)) == []
    scene.lightcuts.use_indirect = True
    area.visible_diffuse = False                         # diffuse rays do not hit it
    assert _transparent(_warnings(scene)) == []
    bpy.data.objects["Light"].data.shadow_soft_size = 0.1
    found = _transparent(_warnings(scene))
    assert len(found) == 1 and "'Light'" in found[0], found
