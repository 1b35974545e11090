"""IES profiles against Cycles 5.0.1 (tests/data/make_ies_refs.py,
tests/data/ies_scenes.py): the meaning of lightcuts_core/ies.py (the
candela scale, the orientation in the light's frame, the interpolation)
checked on a floor lit by one turned point light whose Emission Strength
is an IES Texture (external file and internal text): the floor's radiance
rho/pi x P/(4 pi) x Fac(R^T d) x cos / d^2 at each pixel centre against
Cycles' pixels, mean relative error <= 2%. The same with the light's
rotation ignored, or without the profile, is far off, so the test can
fail. And Lightcuts' render of the scenes (the point light and a spot
light of cone 120 deg with the profile) against Cycles', mean relative
error <= 2%, bias <= 0.5%."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

import check_units  # noqa: E402
from blender_scenes import cycles_reference  # noqa: E402
import ies_scenes  # noqa: E402
from lightcuts_core.ies import load_ies  # noqa: E402

MEAN_REL_ERR = 0.02


def reference(name):
    return cycles_reference(f"cycles_ies_{name}.exr", "make_ies_refs.py")


def floor_radiance(rotation):
    """(SIZE*SIZE,) the floor's radiance at the pixel centres from the core's
    profile, the light turned by `rotation` (3,3) (None: no profile)."""
    x = ies_scenes.pixel_points().reshape(-1, 3)
    d = x - np.array(ies_scenes.LIGHT_LOCATION)
    dist = np.linalg.norm(d, axis=1)
    fac = 1.0 if rotation is None else load_ies(ies_scenes.IES_FILE).evaluate(d @ rotation)   # R^T d
    intensity = ies_scenes.POWER / (4 * np.pi) * fac
    return ies_scenes.ALBEDO / np.pi * intensity * (-d[:, 2] / dist) / dist ** 2


def _stats(img, ref):
    m = ref > 0.01 * ref.mean()
    rel = np.abs(img[m] - ref[m]) / ref[m]
    return float(rel.mean()), float(np.percentile(rel, 95)), int(m.sum())


@pytest.mark.parametrize("name", ("external", "internal"))
def test_ies_profile_meaning_matches_cycles(name):
    import mathutils
    rot = np.array(mathutils.Euler(ies_scenes.LIGHT_ROTATION, "XYZ").to_matrix())
    ref = reference(name)[..., 1].ravel()          # (a white light: every channel alike)
    mean, p95, n = _stats(floor_radiance(rot), ref)
    unturned, _, _ = _stats(floor_radiance(np.eye(3)), ref)
    uniform, _, _ = _stats(floor_radiance(None), ref)
    print(f"IES {name}: mean |rel err| {100 * mean:.3f}%, p95 {100 * p95:.3f}% over {n} px; rotation "
          f"ignored {100 * unturned:.1f}%, no profile {100 * uniform:.1f}%")
    assert mean <= MEAN_REL_ERR
    assert unturned > 5 * MEAN_REL_ERR and uniform > 5 * MEAN_REL_ERR


@pytest.mark.parametrize("name", ies_scenes.NAMES)
def test_lightcuts_renders_ies_lights_as_cycles(addon, name):
    scene = ies_scenes.build(name)
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.spp = 1
    from blender_scenes import render_lightcuts
    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    assert not [m for level, m in record["reports"] if "IES" in m or "Profile" in m], record["reports"]
    assert record["scene"].ies_omni is not None
    stats = check_units.compare(record["result"].radiance.astype(np.float64), reference(name))
    print(f"Lightcuts IES {name}: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias "
          f"{100 * stats['bias']:+.3f}%, p95 {100 * stats['p95_rel_err']:.3f}% over {stats['pixels']} px")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= 0.005, stats


def test_ies_elsewhere_is_named(addon):
    ies_scenes.build("external")
    light = bpy.data.objects["PointIES"].data
    tree = light.node_tree
    em = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission")
    tex = tree.nodes["Profile"]
    maths = tree.nodes.new("ShaderNodeMath")           # Fac through a Math node: not rendered
    tree.links.new(tex.outputs["Fac"], maths.inputs[0])
    tree.links.new(maths.outputs[0], em.inputs["Strength"])
    arrays, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 256, 0)
    assert any("PointIES" in w and "Profile" in w and "IES" in w for w in warnings), warnings
    assert arrays.get("ies_omni") is None
    tree.links.new(tex.outputs["Fac"], em.inputs["Strength"])
    tex.filepath = "//no_such_profile.ies"                # a missing file: named, rendered uniform
    arrays, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 256, 0)
    assert any("PointIES" in w and "no_such_profile.ies" in w for w in warnings), warnings


TYPE_B = ("IESNA:LM-63-2002\n[TEST] type B\nTILT=NONE\n1 1000 1 2 1 2 2 0 0 0\n1.0 1.0 10\n0 90\n0\n"
          "100 50\n")


@pytest.mark.parametrize("where", ("file", "text"))
def test_type_b_profile_is_named_with_its_light_and_file(addon, tmp_path, where):
    """A type B profile (only type C is read) as the external file or the
    internal text of the IES node: a warning names the light, the node,
    the file (or text block) and the type; the light shines uniformly."""
    ies_scenes.build("external")
    tex = bpy.data.objects["PointIES"].data.node_tree.nodes["Profile"]
    if where == "file":
        path = tmp_path / "type_b.ies"
        path.write_text(TYPE_B)
        tex.mode, tex.filepath = "EXTERNAL", str(path)
        name = "type_b.ies"
    else:
        text = bpy.data.texts.new("TypeB")
        text.from_string(TYPE_B)
        tex.mode, tex.ies = "INTERNAL", text
        name = "'TypeB'"
    arrays, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 256, 0)
    hits = [w for w in warnings if "PointIES" in w and "Profile" in w and name in w and "type B" in w]
    assert len(hits) == 1, warnings
    assert arrays.get("ies_omni") is None


def test_ies_on_an_area_light_is_named(addon):
    """An IES Texture on an area light's Emission Strength: named with the
    light and the node, the light rendered without it."""
    ies_scenes.build("external")
    src = bpy.data.objects["PointIES"].data
    area = bpy.data.lights.new("AreaIES", "AREA")
    area.use_nodes = True
    tree = area.node_tree
    em = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission")
    tex = tree.nodes.new("ShaderNodeTexIES")
    tex.name = "AreaProfile"
    tex.mode, tex.filepath = "EXTERNAL", src.node_tree.nodes["Profile"].filepath
    tree.links.new(tex.outputs["Fac"], em.inputs["Strength"])
    ob = bpy.data.objects.new("AreaIES", area)
    ob.location = (0.5, 0.5, 2.0)
    bpy.context.scene.collection.objects.link(ob)
    arrays, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 256, 0)
    assert any("AreaIES" in w and "AreaProfile" in w and "IES" in w for w in warnings), warnings
