"""Ray Visibility, light linking and shadow linking against Cycles 5.0.1
(tests/data/make_light_rule_refs.py, tests/data/light_rule_scenes.py):
the matched point-light scene with an object that casts no shadow, a light
whose shadow rays are skipped and an object hidden from the camera
("visibility"), a light linked to two objects and a light whose shadows
only one object blocks ("linking"). Mean relative luminance error <= 2%
and bias <= 0.5% over the lit pixels (as test_cycles_match.py); the same
scene without the rules differs from Cycles' by far more, so the test can
fail."""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units  # noqa: E402
from blender_scenes import cycles_reference, render_with_lightcuts  # noqa: E402
import light_rule_scenes  # noqa: E402

MEAN_REL_ERR = 0.02
BIAS = 0.005


def reference(name):
    return cycles_reference(f"cycles_rules_{name}.exr", "make_light_rule_refs.py")


def render(scene):
    return render_with_lightcuts(scene)


@pytest.mark.parametrize("name", ["visibility", "linking", "lobes", "lobes_glossy"])
def test_light_rules_match_cycles(addon, name):
    scene = light_rule_scenes.build(name)
    record = render(scene)
    assert not [m for level, m in record["reports"] if "not supported" in m or "Ray Visibility >" in m], \
        record["reports"]
    ref = reference(name)
    stats = check_units.compare(record["result"].radiance.astype(np.float64), ref)
    plain = check_units.compare(render(light_rule_scenes.build("groups"))["result"].radiance.astype(np.float64),
                                ref)
    print(f"{name}: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}%, "
          f"95th percentile {100 * stats['p95_rel_err']:.2f}% over {stats['pixels']} px; without the rules: "
          f"mean {100 * plain['mean_rel_err']:.2f}%, 95th percentile {100 * plain['p95_rel_err']:.2f}%")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= BIAS, stats
    assert plain["mean_rel_err"] > 2 * MEAN_REL_ERR or plain["p95_rel_err"] > 10 * stats["p95_rel_err"]


def test_light_group_passes_sum_to_combined_and_match_cycles(addon, tmp_path):
    """View-layer light groups 'warm' (PointWarm) and 'cool' (the other two
    lights): the multilayer EXR holds Combined_warm and Combined_cool; they
    add up to Combined (float precision: every light is in a group, the
    world is black) and each matches Cycles' pass (tests/data/
    cycles_rules_groups_<group>.exr) within 2% mean relative error."""
    from test_passes import read_multilayer_exr
    scene = light_rule_scenes.build("groups")
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    path = tmp_path / "groups.exr"
    scene.render.filepath = str(path)
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.spp = 1
    bpy.ops.render.render(write_still=True)
    from lightcuts_addon import engine
    record = engine.LAST_RENDER
    assert record["error"] is None, record["reports"]
    assert not [m for level, m in record["reports"] if "group" in m], record["reports"]
    channels = read_multilayer_exr(path)

    def layer(name):
        return np.stack([channels[f"ViewLayer.{name}.{c}"] for c in "RGB"], -1).astype(np.float64)

    combined = layer("Combined")
    groups = {g: layer(f"Combined_{g}") for g in light_rule_scenes.GROUPS}
    total = sum(groups.values())
    np.testing.assert_allclose(total, combined, rtol=1e-5, atol=1e-6 * combined.max())
    for g, image in groups.items():
        ref = np.asarray(oiio.ImageBuf(os.path.join(DATA, f"cycles_rules_groups_{g}.exr")).get_pixels(oiio.FLOAT),
                         np.float64)[..., :3]
        stats = check_units.compare(image, ref)
        other = check_units.compare(combined, ref)
        print(f"Combined_{g}: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}%, "
              f"95th percentile {100 * stats['p95_rel_err']:.2f}% over {stats['pixels']} px "
              f"(Combined against it: mean {100 * other['mean_rel_err']:.1f}%)")
        assert stats["mean_rel_err"] <= MEAN_REL_ERR, (g, stats)
        assert abs(stats["bias"]) <= BIAS, (g, stats)
        assert other["mean_rel_err"] > 5 * MEAN_REL_ERR
    # the Render Layers node offers the group passes
    tree = bpy.data.node_groups.new("Compositing", "CompositorNodeTree")
    scene.compositing_node_group = tree
    node = tree.nodes.new("CompositorNodeRLayers")
    node.scene = scene
    outputs = {s.name for s in node.outputs if s.enabled}
    assert {"Combined_warm", "Combined_cool"} <= outputs, sorted(outputs)


@pytest.mark.parametrize("indirect_only", [False, True])
def test_holdout_matches_cycles(addon, indirect_only):
    """BoxA a holdout, BoxB in a Holdout collection: where Cycles leaves
    the pixel transparent (alpha 0 with the film opaque, black) so does
    Lightcuts (RenderResult.holdout 1, alpha 0, black), and the rest of the
    image (the boxes' shadows included) matches Cycles within 2%. (The
    core's alpha is 0 on the background too, film transparent or not:
    RenderResult.holdout tells them apart.) With both boxes' collections
    also Indirect Only the image is the same: Cycles does not hide a
    holdout from the camera (intern/cycles/blender/object.cpp:
    use_indirect_only = !use_holdout && BASE_INDIRECT_ONLY)."""
    scene = light_rule_scenes.build("holdout")
    if indirect_only:
        coll = bpy.data.collections.new("Bounce")
        scene.collection.children.link(coll)
        scene.collection.objects.unlink(bpy.data.objects["BoxA"])
        coll.objects.link(bpy.data.objects["BoxA"])
        for name in ("Masked", "Bounce"):
            bpy.context.view_layer.layer_collection.children[name].indirect_only = True
    record = render(scene)
    assert not [m for level, m in record["reports"] if "Holdout" in m], record["reports"]
    ref = reference("holdout")
    alpha_ref = np.asarray(oiio.ImageBuf(os.path.join(DATA, "cycles_rules_holdout_alpha.exr")).get_pixels(oiio.FLOAT),
                           np.float64)[..., 0]
    res = record["result"]
    hole = alpha_ref < 0.5
    assert hole.sum() > 200
    agree = (res.holdout > 0.5) == hole
    assert agree.mean() >= 0.995, (agree.size - agree.sum())
    np.testing.assert_array_equal(res.radiance[hole & agree], 0)
    np.testing.assert_array_equal(res.alpha[hole & agree], 0)
    stats = check_units.compare(res.radiance.astype(np.float64), ref)
    print(f"holdout: {hole.sum()} transparent px (alpha agrees on {agree.mean():.4f}), mean |rel err| "
          f"{100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}% over {stats['pixels']} px")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= BIAS, stats


def test_an_emissive_objects_light_goes_to_its_group(addon):
    """BoxB emissive (an Emission shader) and in light group 'cool': the
    oriented lights on its triangles are in that group's light set, and the
    groups add up to the light at the shading points (Combined less the
    emitters seen, the Emission pass)."""
    scene = light_rule_scenes.build("groups")
    mat = bpy.data.materials["BoxB"]
    nt = mat.node_tree
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    emit = nt.nodes.new("ShaderNodeEmission")
    emit.inputs["Strength"].default_value = 3.0
    nt.links.new(emit.outputs[0], out.inputs["Surface"])
    bpy.data.objects["BoxB"].lightgroup = "cool"
    record = render(scene)
    lc = record["scene"]
    emitters = lc.light_set_oriented                       # (no area lights: every oriented light is BoxB's)
    assert emitters.size > 0
    cool = lc.light_group_names.index("cool")
    np.testing.assert_array_equal(lc.light_set_group[emitters], cool)
    res = record["result"]
    lit = res.radiance - res.emission
    np.testing.assert_allclose(res.light_groups.sum(2), lit, rtol=1e-5, atol=1e-6 * lit.max())
    assert res.light_groups[..., cool, :].sum() > 0


@pytest.mark.parametrize("transparent", [False, True])
def test_holdout_alpha_in_the_exr_is_cycles(addon, tmp_path, transparent):
    """The Combined pass's alpha in the multilayer EXR: with the film opaque
    it equals Cycles' (1, 0 where the holdouts are seen: every pixel of
    tests/data/cycles_rules_holdout_alpha.exr); with the film transparent
    it is the core's coverage (the background 0 too)."""
    from test_passes import read_multilayer_exr
    scene = light_rule_scenes.build("holdout")
    scene.render.film_transparent = transparent
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    path = tmp_path / "holdout.exr"
    scene.render.filepath = str(path)
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.spp = 1
    bpy.ops.render.render(write_still=True)
    from lightcuts_addon import engine
    assert engine.LAST_RENDER["error"] is None, engine.LAST_RENDER["reports"]
    alpha = read_multilayer_exr(path)["ViewLayer.Combined.A"].astype(np.float64)
    if transparent:
        np.testing.assert_array_equal(alpha, engine.LAST_RENDER["result"].alpha)
        assert (alpha == 0).sum() > (engine.LAST_RENDER["result"].holdout > 0.5).sum()   # (+ the background)
        return
    ref = np.asarray(oiio.ImageBuf(os.path.join(DATA, "cycles_rules_holdout_alpha.exr")).get_pixels(oiio.FLOAT),
                     np.float64)[..., 0]
    agree = np.abs(alpha - ref) < 0.01
    assert agree.mean() >= 0.995, (agree.size - agree.sum())
    assert (ref > 0.99).sum() > (ref < 0.01).sum() > 200
