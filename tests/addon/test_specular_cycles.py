"""Specular paths against converged Cycles renders (issue 13, items 4, 5, 7).

The scenes of specular_scenes.py (glass sphere, glass pane, mirror, a
roughness-0.05 metal reflecting an area light, an alpha card, a leaf cut out
of an image texture's alpha, an emissive
screen seen directly and in a mirror, a roughness-0.3 cube under a sky and a
5 degree sun, a roughness-0.3 glass pane and sphere, Refraction BSDF pane,
Beckmann glass pane and the rough pane with a lamp behind it, lit through
its BTDF: lightcuts_core/dielectric.py) rendered by the Lightcuts engine (pixel-centre sampling, spp 1,
the scene's Light Paths limits) against tests/data/cycles_spec_<kind>.exr
(tests/data/make_specular_refs.py). Over the pixels whose reference
luminance exceeds 1% of the mean:

- mean relative luminance error <= 3% (1.5% for glossy_sky);
- no spikes: no pixel brighter than Cycles' brightest by more than 10%
  (beckmann_glass_pane's bottom edge too, since the glossy rays split
  inside the glass near total internal reflection: specular.INSIDE_SPLIT);
- refraction_pane (a Refraction BSDF): |bias| <= 0.5%; tinted_glass_pane
  (a Principled glass of Specular Tint (1, 0.3, 0)): mean error <= 1%,
  |bias| <= 0.3%;
- glossy_env, the same cube under an image world: the largest 4x4 block's
  error <= 5% (its sky's lights widen the lobes they light by the solid
  angle each stands for, lightcuts_core/envmap.envmap_lights);
- sphere_mirror: the mirror's images of a point light's disk and a spot's
  sphere within 3% over their pixels (test_sphere_lights_seen_in_mirror);
- sun_mirror: a floor mirror's image of an 8 deg sun's disk within 3% over
  its pixels (test_sun_disk_seen_in_mirror);
- glossy_sky, no blotches: the largest relative error of a 4x4 block's
  summed luminance <= 5% (the Principled specular layer a GGX lobe as
  Cycles shades it, lightcuts_core/microfacet.py: 13.45% as one Phong lobe,
  the cube's top face 3-10% dark where GGX's tail reflects the sun).
"""

import math
import importlib
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units  # noqa: E402
import specular_scenes  # noqa: E402
from blender_scenes import block_errors  # noqa: E402  (tools/bench/bench_rough_glass reads it here)

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
# tinted_glass_pane: both lobes' generalized Schlick Fresnel tinted as Cycles
# tints them (lightcuts_core/surface.py): 0.29%, bias +0.06% (1.27%, +0.78%
# with the smooth reflection's untinted F_d: G B +0.95% +1.31%)
MEAN_REL_ERR = {"glossy_sky": 0.015, "tinted_glass_pane": 0.01}
DEFAULT_MEAN_REL_ERR = 0.03
SPIKE = 1.10
BLOCK_ERR = 0.05
BUDGET = 4096
# Light budget per kind: glossy_env's image sky at 1,024 lights, where its
# samples are sparse enough to show blotches unwidened (measured on the
# cube's top face: largest 4x4 block 9.74% unwidened, 4.18% widened; at
# 4,096: 4.56% / 4.59%, the top face 3.4% / 2.1%)
BUDGETS = {"glossy_env": 1024}
# Lightcuts error threshold per kind (the engine's default 0.02): the uniform
# sky as in test_cycles_match (at 0.02 the floor came out 2-3% bright).
ERROR = {"glossy_sky": 0.01, "glossy_env": 0.01}
# Glossy Samples per kind (the engine's default otherwise): the glossy floor's
# light is its glossy bounce, whose noise at spp 1 the samples average.
# |bias| bound per kind: the Refraction BSDF pane, whose refraction without
# Fresnel (Cycles' refraction-only closure) is 2.7% brighter than with (1-F)^2
# tinted_glass_pane (a Principled glass of Specular Tint (1, 0.3, 0)): its
# refraction k (1 - F_d) and reflection (1 - k) + k F_d per channel as Cycles
MAX_BIAS = {"refraction_pane": 0.005, "tinted_glass_pane": 0.003, "rough_refraction_pane": 0.005}
# rough_refraction_pane: the pane's light is all sampled refraction (no
# reflection lobe lit by Lightcuts beside it): 3.14% at 32, 2.45% at 64;
# rough_glass_backlit: the lamp's glow is the pane's far face lit through its
# transmission lobe at the ends of each pixel's refraction rays: 3.34% at
# 32, 1.98% at 64 (its reference's own noise 2.33% rms)
GLOSSY_SAMPLES = {"glossy_floor": 32, "rough_glass_pane": 32, "rough_glass_sphere": 32, "rough_glass_backlit": 64,
                  "rough_refraction_pane": 64, "beckmann_glass_pane": 32}


def _reference(kind):
    path = os.path.join(DATA, f"cycles_spec_{kind}.exr")
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_specular_refs.py {kind}")
    from tools.bench.cycles_reference import read_rgb
    return read_rgb(path)


def render_lightcuts(kind, tmp_path, addon):
    scene = specular_scenes.build_scene(kind)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = BUDGETS.get(kind, BUDGET)
    props.seed = 0
    props.error = ERROR.get(kind, 0.02)
    if kind in GLOSSY_SAMPLES:
        props.glossy_samples = GLOSSY_SAMPLES[kind]
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / f"lightcuts_{kind}.exr")
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    from tools.bench.cycles_reference import read_rgb
    return read_rgb(scene.render.filepath), engine.LAST_RENDER


@pytest.mark.parametrize("kind", specular_scenes.KINDS)
def test_specular_paths_match_cycles(kind, addon, tmp_path):
    ref = _reference(kind)
    img, last = render_lightcuts(kind, tmp_path, addon)
    stats = check_units.compare(img, ref)
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    blocks = block_errors(img, ref)
    print(f"{kind}: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}%, "
          f"brightest {y.max():.4g} / Cycles {yr.max():.4g}, largest 4x4 block error {100 * blocks.max():.2f}%, "
          f"{stats['pixels']} px, R G B sums / Cycles' {img.reshape(-1, 3).sum(0) / ref.reshape(-1, 3).sum(0)}")
    assert stats["pixels"] > 1000
    assert stats["mean_rel_err"] <= MEAN_REL_ERR.get(kind, DEFAULT_MEAN_REL_ERR), stats
    assert y.max() <= SPIKE * yr.max(), (y.max(), yr.max())
    if kind in MAX_BIAS:
        assert abs(stats["bias"]) <= MAX_BIAS[kind], stats


def test_glossy_cube_under_sky_has_no_block_errors(addon, tmp_path):
    ref = _reference("glossy_sky")
    img, _ = render_lightcuts("glossy_sky", tmp_path, addon)
    blocks = block_errors(img, ref)
    print(f"glossy_sky: largest 4x4 block error {100 * blocks.max():.2f}%")
    assert blocks.max() <= BLOCK_ERR, blocks.max()


def test_glossy_cube_under_image_world_has_no_block_errors(addon, tmp_path):
    ref = _reference("glossy_env")
    img, last = render_lightcuts("glossy_env", tmp_path, addon)
    blocks = block_errors(img, ref)
    omega = last["scene"].directional_solid_angle
    print(f"glossy_env: largest 4x4 block error {100 * blocks.max():.2f}%, {omega.size} sky lights standing for "
          f"{omega.min():.3g}-{omega.max():.3g} sr")
    assert omega.size > 100 and omega.min() > 0
    assert blocks.max() <= BLOCK_ERR, blocks.max()


def test_sphere_lights_seen_in_mirror(addon, tmp_path):
    """sphere_mirror: the mirror's images of the point light's disk (Soft
    Falloff) and the spot's sphere (its cone's edge across it) have Cycles'
    radiance, P / (4 pi * pi r^2) x the mirror's colour x the spot's cone,
    within 3% over their pixels (reference luminance > 10, about 40 px),
    and the same pixels are lit; with the bulb's Ray Visibility > Glossy off
    it is gone from the mirror, as in Cycles (the test can fail)."""
    ref = _reference("sphere_mirror")
    img, last = render_lightcuts("sphere_mirror", tmp_path, addon)
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    shapes = yr > 10.0
    rel = np.abs(y[shapes] - yr[shapes]) / yr[shapes]
    print(f"sphere_mirror shapes: {shapes.sum()} px, mean |rel err| {100 * rel.mean():.3f}%, "
          f"max {100 * rel.max():.2f}%, lit by Lightcuts {(y > 10.0).sum()} px")
    assert shapes.sum() >= 30
    assert rel.mean() <= 0.03, rel.mean()
    assert ((y > 10.0) == shapes).mean() > 0.998
    assert last["scene"].sphere_center.shape[0] == 2
    bpy.data.objects["Bulb"].visible_glossy = False
    engine = importlib.import_module(addon.__name__ + ".engine")
    bpy.ops.render.render(write_still=True)
    assert engine.LAST_RENDER.get("error") is None
    from tools.bench.cycles_reference import read_rgb
    hidden = read_rgb(bpy.context.scene.render.filepath) @ LUMINANCE
    assert 10 <= (shapes & (hidden < 5.0)).sum() < shapes.sum()     # the bulb's image only


def test_sun_disk_seen_in_mirror(addon, tmp_path):
    """sun_mirror: a floor mirror shows the disk of a sun of angle 8 deg at
    Cycles' radiance, E / (pi sin^2(4 deg)) x the mirror's colour, within 3%
    over its pixels (reference luminance > 10, about 120 px), the same
    pixels lit; with the sun's Ray Visibility > Glossy off it is gone, as in
    Cycles (the test can fail)."""
    ref = _reference("sun_mirror")
    img, last = render_lightcuts("sun_mirror", tmp_path, addon)
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    disk = yr > 10.0
    rel = np.abs(y[disk] - yr[disk]) / yr[disk]
    print(f"sun_mirror disk: {disk.sum()} px, mean |rel err| {100 * rel.mean():.3f}%, max {100 * rel.max():.2f}%, "
          f"lit by Lightcuts {(y > 10.0).sum()} px")
    assert disk.sum() >= 80
    assert rel.mean() <= 0.03, rel.mean()
    assert ((y > 10.0) == disk).mean() > 0.998
    assert last["scene"].sun_direction.shape[0] == 1
    bpy.data.objects["Sun"].visible_glossy = False
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert engine.LAST_RENDER.get("error") is None
    from tools.bench.cycles_reference import read_rgb
    hidden = read_rgb(bpy.context.scene.render.filepath) @ LUMINANCE
    assert (hidden[disk] < 5.0).all()


@pytest.mark.parametrize("kind, world_lights", [("glossy_floor", 0), ("glossy_sky", 1)])
def test_export_says_what_the_lights_stand_for(kind, world_lights, addon, tmp_path):
    """The exported scene tells the glossy rays what the lights stand for:
    emissive surfaces always (emission.py turns each into emitter lights),
    the world when it is directional lights (a black world is none)."""
    _, last = render_lightcuts(kind, tmp_path, addon)
    scene = last["scene"]
    assert scene.emission_as_lights == 1
    assert scene.world_as_lights == world_lights


def test_light_linking_hides_a_sphere_light_from_an_excluded_mirror(addon, tmp_path):
    """sphere_mirror with the Mirror excluded from the Bulb's light linking
    (receiver collection, EXCLUDE): Cycles (rendered here, 64 spp: a disk of
    luminance > 10 is far above its noise) no longer shows the bulb's disk
    in the mirror (rays leaving the mirror do not see it), only the spot's
    sphere; Lightcuts alike (light_shapes.sphere_radiance's receiver).
    Without linking both show it (the test can fail)."""
    ref = _reference("sphere_mirror")
    shapes = ref @ LUMINANCE > 10.0
    scene = specular_scenes.build_scene("sphere_mirror")
    coll = bpy.data.collections.new("BulbReceivers")
    coll.objects.link(bpy.data.objects["Mirror"])
    coll.collection_objects[0].light_linking.link_state = "EXCLUDE"
    bpy.data.objects["Bulb"].light_linking.receiver_collection = coll
    specular_scenes.cycles_settings_specular(scene, 64, 1)
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / "cycles_linked.exr")
    bpy.ops.render.render(write_still=True)
    from tools.bench.cycles_reference import read_rgb
    cycles = read_rgb(scene.render.filepath) @ LUMINANCE
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.spp = 1
    scene.lightcuts.light_budget = BUDGETS.get("sphere_mirror", BUDGET)
    scene.render.filepath = str(tmp_path / "lightcuts_linked.exr")
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    ours = read_rgb(scene.render.filepath) @ LUMINANCE
    gone_cycles, gone_ours = shapes & (cycles < 5.0), shapes & (ours < 5.0)
    print(f"linked bulb: {shapes.sum()} shape px, gone in Cycles {gone_cycles.sum()}, in Lightcuts "
          f"{gone_ours.sum()}, the same {(gone_cycles == gone_ours)[shapes].mean():.3f}")
    assert 10 <= gone_cycles.sum() < shapes.sum()          # the bulb's image only (the spot's stays)
    assert (gone_cycles == gone_ours)[shapes].mean() > 0.95
    assert not [m for level, m in engine.LAST_RENDER["reports"] if "linking does not hide" in m]


def _render_linked(scene, path, cycles_samples=None):
    from tools.bench.cycles_reference import read_rgb
    if cycles_samples:
        specular_scenes.cycles_settings_specular(scene, cycles_samples, 1)
    else:
        scene.render.engine = "LIGHTCUTS"
        scene.lightcuts.spp = 1
        scene.lightcuts.light_budget = BUDGETS.get("sphere_mirror", BUDGET)
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return read_rgb(scene.render.filepath) @ LUMINANCE


def test_light_linking_hides_an_area_light_from_an_excluded_mirror(addon, tmp_path):
    """sphere_mirror plus a 1 m area light seen in the mirror: with the
    Mirror excluded from the area light's linking, Cycles (rendered here,
    32 spp) no longer shows its image, and Lightcuts alike
    (specular.area_radiance's receiver); the bulb's and spot's stay."""
    scene = specular_scenes.build_scene("sphere_mirror")
    panel = bpy.data.lights.new("Panel", "AREA")
    panel.energy, panel.size = 400.0, 1.0
    ob = bpy.data.objects.new("Panel", panel)
    ob.location = (-0.8, -1.5, 1.4)
    ob.rotation_euler = (math.radians(90), 0.0, 0.0)     # facing the mirror (its -Z along +y)
    scene.collection.objects.link(ob)
    bpy.context.view_layer.update()
    before = _render_linked(scene, tmp_path / "cycles_unlinked.exr", 32)
    coll = bpy.data.collections.new("PanelReceivers")
    coll.objects.link(bpy.data.objects["Mirror"])
    coll.collection_objects[0].light_linking.link_state = "EXCLUDE"
    ob.light_linking.receiver_collection = coll
    cycles = _render_linked(scene, tmp_path / "cycles_linked.exr", 32)
    ours = _render_linked(scene, tmp_path / "lightcuts_linked.exr")
    bright = before > 10.0
    gone_cycles, gone_ours = bright & (cycles < 5.0), bright & (ours < 5.0)
    print(f"linked area light: {bright.sum()} bright px, gone in Cycles {gone_cycles.sum()}, in Lightcuts "
          f"{gone_ours.sum()}, the same {(gone_cycles == gone_ours)[bright].mean():.3f}")
    assert 10 <= gone_cycles.sum() < bright.sum()
    assert (gone_cycles == gone_ours)[bright].mean() > 0.95
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert not [m for level, m in engine.LAST_RENDER["reports"] if "linking does not hide" in m]


def test_light_linking_hides_a_sun_from_an_excluded_mirror(addon, tmp_path):
    """sun_mirror with the FloorMirror excluded from the Sun's linking:
    Cycles (rendered here, 32 spp) no longer shows the sun's disk in it, and
    Lightcuts alike (light_shapes.sun_radiance's receiver)."""
    ref = _reference("sun_mirror")
    disk = ref @ LUMINANCE > 10.0
    scene = specular_scenes.build_scene("sun_mirror")
    coll = bpy.data.collections.new("SunReceivers")
    coll.objects.link(bpy.data.objects["FloorMirror"])
    coll.collection_objects[0].light_linking.link_state = "EXCLUDE"
    bpy.data.objects["Sun"].light_linking.receiver_collection = coll
    cycles = _render_linked(scene, tmp_path / "cycles_linked.exr", 32)
    ours = _render_linked(scene, tmp_path / "lightcuts_linked.exr")
    gone_cycles, gone_ours = disk & (cycles < 5.0), disk & (ours < 5.0)
    print(f"linked sun: {disk.sum()} disk px, gone in Cycles {gone_cycles.sum()}, in Lightcuts "
          f"{gone_ours.sum()}, the same {(gone_cycles == gone_ours)[disk].mean():.3f}")
    assert gone_cycles.sum() >= 0.9 * disk.sum()
    assert (gone_cycles == gone_ours)[disk].mean() > 0.95


def test_light_linking_hides_an_emitter_from_an_excluded_mirror(addon, tmp_path):
    """screen with the Mirror excluded from the emissive Screen's light
    linking: Cycles (rendered here, 16 spp, linked and not) no longer shows
    the screen in the mirror (about 90 px), and Lightcuts alike (the
    emission seen by rays leaving the mirror, Scene.object_emission_set)."""
    scene = specular_scenes.build_scene("screen")
    before = _render_linked(scene, tmp_path / "cycles_unlinked.exr", 16)
    coll = bpy.data.collections.new("ScreenReceivers")
    coll.objects.link(bpy.data.objects["Mirror"])
    coll.collection_objects[0].light_linking.link_state = "EXCLUDE"
    bpy.data.objects["Screen"].light_linking.receiver_collection = coll
    cycles = _render_linked(scene, tmp_path / "cycles_linked.exr", 16)
    ours = _render_linked(scene, tmp_path / "lightcuts_linked.exr")
    gone = np.abs(before - cycles) > 0.5 * np.maximum(before, 1e-3)
    print(f"linked emitter: {gone.sum()} px gone in Cycles (mean {before[gone].mean():.3f} -> "
          f"{cycles[gone].mean():.3f}), Lightcuts {ours[gone].mean():.3f}; elsewhere Lightcuts / Cycles "
          f"{ours[~gone].sum() / cycles[~gone].sum():.4f}")
    assert gone.sum() >= 50
    assert abs(ours[gone].mean() - cycles[gone].mean()) < 0.1 * before[gone].mean()
    assert abs(ours[~gone].sum() / cycles[~gone].sum() - 1) < 0.02
