"""Light node trees against Cycles 5.0.1 (tests/data/make_light_node_refs.py,
tests/data/light_node_scenes.py): the matched point-light scene with
PointWarm emitting through Emission Strength 3 x a Blackbody 3000 K colour
and PointExposure through an RGB x Mix (Multiply) colour and a Math
strength. Mean relative luminance error <= 2% and bias <= 0.5% over the lit
pixels (as test_cycles_match.py); the same scene with the node trees
ignored differs from Cycles' by far more, so the test can fail. Also: the
Blackbody colour against Blender's own temperature colour, and a node the
exporter does not evaluate is named in a warning."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

import check_units  # noqa: E402
from blender_scenes import cycles_reference, render_with_lightcuts  # noqa: E402
import light_node_scenes  # noqa: E402

MEAN_REL_ERR = 0.02
BIAS = 0.005


def reference(name):
    return cycles_reference(f"cycles_lightnodes_{name}.exr", "make_light_node_refs.py")


def render(scene):
    return render_with_lightcuts(scene)


def test_light_node_trees_match_cycles(addon):
    scene = light_node_scenes.build("nodes")
    record = render(scene)
    assert not [m for level, m in record["reports"] if "Light '" in m], record["reports"]
    ref = reference("nodes")
    stats = check_units.compare(record["result"].radiance.astype(np.float64), ref)
    for ob in bpy.data.objects:                       # the same scene, node trees off
        if ob.type == "LIGHT":
            ob.data.use_nodes = False
    plain = check_units.compare(render(scene)["result"].radiance.astype(np.float64), ref)
    print(f"light nodes: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}%, "
          f"95th percentile {100 * stats['p95_rel_err']:.2f}% over {stats['pixels']} px, RGB ratio "
          f"{' '.join(f'{r:.4f}' for r in stats['ratio_rgb'])}; node trees ignored: mean "
          f"{100 * plain['mean_rel_err']:.2f}%")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= BIAS, stats
    assert plain["mean_rel_err"] > 10 * MEAN_REL_ERR


def test_blackbody_colour_is_blenders():
    """Cycles' fit (the Blackbody node and Light.temperature_color share it),
    over every interval of the fit and both ends (Light.temperature: >= 800 K)."""
    from lightcuts_core.blackbody import blackbody_rgb
    light = bpy.data.lights.new("BlackbodyProbe", "POINT")
    light.use_temperature = True
    temps = np.array([800.0, 900.0, 1000.0, 1300.0, 1500.0, 2000.0, 3000.0, 4000.0, 5000.0, 6500.0,
                      8000.0, 11999.0, 12000.0, 20000.0])
    blender = []
    for t in temps:
        light.temperature = t
        blender.append(light.temperature_color[:3])
    bpy.data.lights.remove(light)
    ours = blackbody_rgb(temps)
    np.testing.assert_allclose(ours, np.array(blender), rtol=1e-5, atol=1e-6)   # float precision


def test_unevaluated_nodes_are_named(addon):
    light_node_scenes.build("nodes")
    tree = bpy.data.objects["PointTemperature"].data.node_tree
    em = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission")
    tex = tree.nodes.new("ShaderNodeTexNoise")
    tex.name = "Flicker"
    tree.links.new(tex.outputs["Fac"], em.inputs["Strength"])
    arrays, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 256, 0)
    assert any("PointTemperature" in w and "Flicker" in w for w in warnings), warnings
    assert not [w for w in warnings if "PointWarm" in w or "PointExposure" in w], warnings
    # PointWarm: colour x power / (4 pi) x Strength 3 x Blackbody(3000 K)
    from lightcuts_core.blackbody import blackbody_rgb
    warm = np.array([1.0, 0.9, 0.8]) * 150.0 / (4 * np.pi) * 3.0 * blackbody_rgb(3000.0)
    np.testing.assert_allclose(arrays["omni_intensity"][0], warm, rtol=1e-5)


def test_light_falloff_quadratic_is_its_strength(addon):
    """Light Falloff in a light's tree (Cycles svm_node_light_falloff, the
    ray length the distance to the shaded point): Quadratic with Smooth 0
    is its Strength, the same factor as that Strength on the Emission
    (matched against Cycles by test_light_node_trees_match_cycles);
    Linear, Constant and Smooth > 0 vary with the distance: named."""
    from lightcuts_addon.export.light_nodes import light_node_factor
    light_node_scenes.build("nodes")
    light = bpy.data.objects["PointTemperature"].data
    tree = light.node_tree
    em = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission")
    for link in list(em.inputs["Strength"].links):
        tree.links.remove(link)
    em.inputs["Strength"].default_value = 5.0
    direct, warnings, _ = light_node_factor(light, "PointTemperature")
    assert not warnings, warnings
    falloff = tree.nodes.new("ShaderNodeLightFalloff")
    falloff.name = "Fade"
    falloff.inputs["Strength"].default_value = 5.0
    em.inputs["Strength"].default_value = 1.0
    tree.links.new(falloff.outputs["Quadratic"], em.inputs["Strength"])
    factor, warnings, _ = light_node_factor(light, "PointTemperature")
    assert not warnings, warnings
    np.testing.assert_allclose(factor, direct, rtol=1e-12)
    assert np.abs(factor - direct / 5.0).max() > 0.1       # (the Strength is read)
    for output, smooth in (("Quadratic", 2.0), ("Linear", 0.0), ("Constant", 0.0)):
        falloff.inputs["Smooth"].default_value = smooth
        tree.links.new(falloff.outputs[output], em.inputs["Strength"])
        warnings = light_node_factor(light, "PointTemperature")[1]
        assert any("PointTemperature" in w and "Fade" in w and "distance" in w for w in warnings), (output, warnings)
