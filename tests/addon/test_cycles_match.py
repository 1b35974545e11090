"""Matched scenes against converged Cycles renders (direct light only).

For each light kind of matched_scenes.py (point, spot, area, sun, world) the
reference tests/data/cycles_<kind>.exr was rendered once by
tests/data/make_cycles_refs.py. Two comparisons per kind, over the pixels
whose reference luminance exceeds 1% of the mean:

- the exported light arrays rendered exactly (every light, every shadow
  ray; tests/data/check_units.py): checks the unit conventions of
  addon/export/lights.py and world.py independently of the engine;
- the scene rendered with engine 'LIGHTCUTS' (pixel-centre sampling, spp 1).

Both must reach a mean relative luminance error <= 1.5% and a global bias
(sum of the difference / sum of the reference) <= 0.5%.
"""

import importlib
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units
import matched_scenes

MEAN_REL_ERR = 0.015
BIAS = 0.005
BUDGET = 4096
# Lightcuts error threshold per kind (the engine's default is 0.02). The
# uniform sky of 4,096 directional lights came out 1.1% dark at 0.02
# (mean error 1.33%, bias -1.14%, measured); at 0.01: 0.58% / -0.34%.
ERROR = {"world": 0.01}


def _reference(kind):
    path = os.path.join(DATA, f"cycles_{kind}.exr")
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_cycles_refs.py {kind}")
    return check_units.read_reference(kind)


def _check(kind, img, what):
    stats = check_units.compare(img, _reference(kind))
    print(f"{what} {kind}: ratio {stats['ratio']:.4f}, mean |rel err| {100 * stats['mean_rel_err']:.3f}%, "
          f"bias {100 * stats['bias']:+.3f}%, {stats['pixels']} px")
    assert stats["pixels"] > 1000
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, (what, kind, stats)
    assert abs(stats["bias"]) <= BIAS, (what, kind, stats)
    return stats


@pytest.mark.parametrize("kind", matched_scenes.KINDS)
def test_exported_units_match_cycles(kind):
    img, arrays, warnings = check_units.exact_render_kind(kind, BUDGET)
    assert not warnings, warnings
    _check(kind, img, "exact")


def test_light_arrays_complete_and_typed():
    matched_scenes.build_scene("area")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    arrays, _ = check_units.lights_mod.export_lights(depsgraph, 100, 0)
    for key in ("omni_position", "omni_intensity", "omni_spot_axis", "oriented_position",
                "oriented_normal", "oriented_intensity", "directional_direction",
                "directional_irradiance"):
        assert arrays[key].dtype == np.float32 and arrays[key].ndim == 2 and arrays[key].shape[1] == 3, key
    for key in ("omni_spot_cos_half", "omni_spot_blend"):
        assert arrays[key].dtype == np.float32 and arrays[key].shape == (0,), key
    assert arrays["omni_position"].shape == (0, 3)
    assert arrays["oriented_position"].shape[0] == 100      # the budget, shared by the 4 area lights
    assert arrays["directional_direction"].shape == (0, 3)


def test_zero_and_negative_lights_are_skipped_with_a_warning():
    scene = matched_scenes.build_scene("point")
    bpy.data.objects["PointWarm"].data.energy = 0.0
    bpy.data.objects["PointExposure"].data.energy = -10.0
    depsgraph = bpy.context.evaluated_depsgraph_get()
    arrays, warnings = check_units.lights_mod.export_lights(depsgraph, 16, 0)
    assert arrays["omni_position"].shape == (1, 3)
    assert any("PointWarm" in w for w in warnings), warnings
    assert any("PointExposure" in w for w in warnings), warnings
    del scene


def test_world_strength_zero_gives_no_lights():
    matched_scenes.build_scene("point")
    colour, arrays, warnings = check_units.world_mod.export_world(bpy.context.evaluated_depsgraph_get(), 64, 0)
    assert arrays["directional_direction"].shape == (0, 3) and not warnings
    assert np.all(colour == 0)


def test_world_environment_texture_of_constant_colour():
    """A constant Environment Texture is a supported world: no warning, the
    camera background is its mean colour x strength, and its few pixels
    merge into at most one light each."""
    scene = matched_scenes.build_scene("world")
    tree = scene.world.node_tree
    image = bpy.data.images.new("sky", 4, 2, float_buffer=True)
    image.pixels.foreach_set(np.tile(np.array([0.2, 0.4, 0.6, 1.0], np.float32), 8))
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = image
    bg = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground")
    tree.links.new(env.outputs["Color"], bg.inputs["Color"])
    colour, arrays, warnings = check_units.world_mod.export_world(bpy.context.evaluated_depsgraph_get(), 64, 0)
    assert not warnings, warnings
    np.testing.assert_allclose(colour, np.array([0.2, 0.4, 0.6]) * 1.5, rtol=1e-5)
    assert 0 < arrays["directional_direction"].shape[0] <= 8


@pytest.mark.parametrize("kind", matched_scenes.KINDS)
def test_lightcuts_engine_matches_cycles(kind, addon, tmp_path):
    pytest.importorskip("lightcuts_core.render", reason="the core's render() has not landed yet")
    scene = matched_scenes.build_scene(kind)
    scene.render.engine = "LIGHTCUTS"
    assert scene.render.engine == "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = BUDGET
    props.seed = 0
    props.error = ERROR.get(kind, 0.02)
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / f"lightcuts_{kind}.exr")
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    import OpenImageIO as oiio
    img = np.asarray(oiio.ImageBuf(scene.render.filepath).get_pixels(oiio.FLOAT), np.float64)[..., :3]
    _check(kind, img, "lightcuts")


def test_instanced_lights_are_exported_per_instance():
    scene = matched_scenes.build_scene("point")
    coll = bpy.data.collections.new("LampSet")
    light = bpy.data.lights.new("Lamp", "POINT")
    light.energy = 4 * np.pi          # I = 1 W/sr
    lamp = bpy.data.objects.new("Lamp", light)
    lamp.location = (0.0, 0.0, 1.0)
    coll.objects.link(lamp)
    for i, x in enumerate((-3.0, 3.0)):
        empty = bpy.data.objects.new(f"LampInstance{i}", None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = coll
        empty.location = (x, 2.0, 0.5)
        scene.collection.objects.link(empty)
    arrays, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 16, 0)
    assert not warnings
    pos = arrays["omni_position"]
    assert pos.shape == (5, 3)          # 3 scene lights + 2 instances (the collection is not linked)
    inst = pos[np.isclose(arrays["omni_intensity"][:, 0], 1.0)]
    np.testing.assert_allclose(sorted(map(tuple, inst)), [(-3.0, 2.0, 1.5), (3.0, 2.0, 1.5)], atol=1e-6)


def test_unsupported_light_features_warn_by_name():
    scene = matched_scenes.build_scene("area")
    bpy.data.objects["AreaDisk"].data.spread = np.radians(60)
    spot_light = bpy.data.lights.new("SquareSpot", "SPOT")
    spot_light.use_square = True
    spot = bpy.data.objects.new("SquareSpot", spot_light)
    spot.location = (0, 0, 3)
    scene.collection.objects.link(spot)
    arrays, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 64, 0)
    assert any("AreaDisk" in w and "spread" in w for w in warnings), warnings
    assert any("SquareSpot" in w and "square" in w for w in warnings), warnings
    assert arrays["omni_position"].shape == (1, 3)
    assert arrays["oriented_position"].shape == (64, 3)
