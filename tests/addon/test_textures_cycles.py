"""Per-hit materials against converged Cycles renders (issue 13): image
textures (sRGB and Non-Color, Closest and Linear), Mapping, a colour
attribute, a Color Ramp on a Gradient, a normal map and a bump map under a
grazing sun, Blender's default surface.

References: tests/data/cycles_tex_<kind>.exr, made by
tests/data/make_texture_refs.py from tests/addon/texture_scenes.py (direct
light, pixel-centre sampling). The Lightcuts engine renders the same scene
(spp 1 at the pixel centre) and is compared over the pixels brighter than
1% of the mean: mean relative luminance error and bias.
"""

import importlib
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import texture_scenes
from blender_scenes import block_errors  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
# (mean relative error, |bias|) per kind, issue 13's figures
LIMITS = {"checker_srgb": (0.015, 0.005), "checker_linear": (0.015, 0.005), "mapping": (0.015, 0.005),
          "color_attr": (0.015, 0.005), "ramp": (0.015, 0.005), "normal_map": (0.02, 0.02),
          "bump": (0.02, 0.02), "noise": (0.015, 0.005), "gabor": (0.015, 0.005), "environment": (0.015, 0.005), "sky": (0.03, 0.03), "default": (0.015, 0.015)}


def compare(img, ref):
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    mask = yr > 0.01 * yr.mean()
    return {"mean_rel_err": float(np.mean(np.abs(y[mask] - yr[mask]) / yr[mask])),
            "bias": float((y[mask] - yr[mask]).sum() / yr[mask].sum()),
            "pixels": int(mask.sum())}


def reference(kind):
    from tools.bench.cycles_reference import read_rgb
    path = os.path.join(DATA, f"cycles_tex_{kind}.exr")
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_texture_refs.py {kind}")
    return read_rgb(path)


def render_lightcuts(kind, tmp_path, error=0.002):
    from blender_scenes import render_exr_with_lightcuts
    return render_exr_with_lightcuts(texture_scenes.build_scene(kind), tmp_path / f"lightcuts_{kind}.exr", error)


@pytest.mark.parametrize("kind", ["checker_srgb", "checker_linear", "mapping", "color_attr", "ramp",
                                  "normal_map", "bump"])
def test_matches_cycles(kind, addon, tmp_path):
    img, record = render_lightcuts(kind, tmp_path)
    stats = compare(img, reference(kind))
    warnings = [m for level, m in record.get("reports", []) if level == 'WARNING']
    print(f"{kind}: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%, "
          f"{stats['pixels']} px; warnings {warnings}")
    assert stats["pixels"] > 1000
    err, bias = LIMITS[kind]
    assert stats["mean_rel_err"] <= err, (kind, stats)
    assert abs(stats["bias"]) <= bias, (kind, stats)
    assert not any("not supported" in w for w in warnings), warnings
    assert record["scene"].mat_program, "the material should vary per point"


def test_default_surface_matches_cycles(addon, tmp_path):
    """A material-less cube on a material-less floor under a uniform world
    and a 5 degree sun renders as Cycles' default surface (a Principled BSDF
    at its defaults), not as a Lambert 0.8 (2.6% too bright, measured);
    no blotches where the sky's directional lights are point-sampled: the
    largest 4x4 block's error <= 5% (issue 13)."""
    img, record = render_lightcuts("default", tmp_path, error=0.005)
    ref = reference("default")
    stats = compare(img, ref)
    blocks = block_errors(img, ref)
    print(f"default: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%, "
          f"largest 4x4 block error {100 * blocks.max():.2f}% of {blocks.size} blocks")
    assert stats["pixels"] > 1000
    assert stats["mean_rel_err"] <= 0.015, stats
    assert abs(stats["bias"]) <= 0.005, stats
    assert blocks.size > 100 and blocks.max() <= 0.05, blocks.max()
    lc = record["scene"]
    assert set(lc.mat_names) == {"Default"} and lc.mat_program and lc.mat_program[0]


def test_noise_texture_is_evaluated_per_hit(addon, tmp_path):
    """A Noise Texture is evaluated per hit (lightcuts_core.noise), not
    baked: issue 13's texture bounds against Cycles (<= 1.5%, bias 0.5%)."""
    img, record = render_lightcuts("noise", tmp_path)
    stats = compare(img, reference("noise"))
    warnings = [m for level, m in record.get("reports", []) if level == 'WARNING']
    print(f"noise: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%; {warnings}")
    assert not warnings, warnings
    assert stats["mean_rel_err"] <= LIMITS["noise"][0], stats
    assert abs(stats["bias"]) <= LIMITS["noise"][1], stats
    assert not [im for im in bpy.data.images if im.name.startswith("LC bake ")]
    from lightcuts_addon.bake import bake_procedurals
    assert bake_procedurals(bpy.context.scene)[0] == 0          # nothing to bake


def test_gabor_texture_matches_cycles(addon, tmp_path):
    """A Gabor Texture is evaluated per hit (lightcuts_core.gabor; baked
    through Cycles before session 16): issue 13's texture bounds, nothing
    baked."""
    img, record = render_lightcuts("gabor", tmp_path)
    stats = compare(img, reference("gabor"))
    warnings = [m for level, m in record.get("reports", []) if level == 'WARNING']
    print(f"gabor: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%; {warnings}")
    assert not warnings, warnings
    assert stats["mean_rel_err"] <= LIMITS["gabor"][0], stats
    assert abs(stats["bias"]) <= LIMITS["gabor"][1], stats
    assert not [im for im in bpy.data.images if im.name.startswith("LC bake ")]
    from lightcuts_addon.bake import bake_procedurals
    assert bake_procedurals(bpy.context.scene)[0] == 0          # nothing to bake


def test_environment_texture_matches_cycles(addon, tmp_path):
    """An Environment Texture in a material is evaluated per hit since
    session 17 (lightcuts_core.environment_texture; baked through Cycles
    before): issue 13's texture bounds, no warning, nothing baked."""
    img, record = render_lightcuts("environment", tmp_path)
    stats = compare(img, reference("environment"))
    warnings = [m for level, m in record.get("reports", []) if level == 'WARNING']
    print(f"environment: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%; {warnings}")
    assert not warnings, warnings
    assert stats["mean_rel_err"] <= LIMITS["environment"][0], stats
    assert abs(stats["bias"]) <= LIMITS["environment"][1], stats
    assert not [im for im in bpy.data.images if im.name.startswith("LC bake ")]
    from lightcuts_addon.bake import bake_procedurals
    assert bake_procedurals(bpy.context.scene)[0] == 0          # nothing to bake


def test_sky_texture_baked_through_cycles_matches(addon, tmp_path):
    """A Sky Texture in a material (not evaluated natively) is baked by
    Blender's Cycles in the pre-render step of a background render
    (addon/bake.py), cached by its hash, and looked up per hit: <= 3%
    against Cycles."""
    img, record = render_lightcuts("sky", tmp_path)
    stats = compare(img, reference("sky"))
    warnings = [m for level, m in record.get("reports", []) if level == 'WARNING']
    print(f"sky: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%; {warnings}")
    assert not any("not supported" in w for w in warnings), warnings
    assert stats["mean_rel_err"] <= LIMITS["sky"][0], stats
    assert abs(stats["bias"]) <= LIMITS["sky"][1], stats
    baked = [im for im in bpy.data.images if im.name.startswith("LC bake ")]
    assert len(baked) == 1
    # a second render reuses the bake (same key: nothing baked again)
    from lightcuts_addon.bake import bake_procedurals
    assert bake_procedurals(bpy.context.scene)[0] == 0
    # a changed node is baked again
    bpy.data.materials["Sky"].node_tree.nodes["Vector Math.001"].inputs[1].default_value = (-0.4, -0.5, 0.4)
    assert bake_procedurals(bpy.context.scene)[0] == 1


@pytest.mark.parametrize("case", ["no_uv", "two_users"])
def test_texture_that_cannot_be_baked_is_named(case, addon, tmp_path):
    """Issue 13, section 2: a Sky Texture (not evaluated natively) that the pre-render bake cannot
    bake over UVs (its object has no UV map; its material is used by two
    objects, whose UV layouts one image cannot hold) is named in the render
    with material, node and socket, and the floor takes the socket's
    average over the material's objects (addon/bake_average.py), checked
    against the mean of the bake over the plane's own UV map (uniform over
    its area; the texture on Generated coordinates is the same on the plane's
    twin), within 1%."""
    scene = texture_scenes.build_scene("sky")
    plane = bpy.data.objects["Plane"]
    from lightcuts_addon.bake import bake_procedurals
    assert bake_procedurals(scene)[0] == 1
    image = next(im for im in bpy.data.images if im.name.startswith("LC bake ") and im.get("lightcuts_valid"))
    pixels = np.empty(image.size[0] * image.size[1] * 4, np.float32)
    image.pixels.foreach_get(pixels)
    over_uvs = pixels.reshape(-1, 4)[:, :3].mean(axis=0)
    if case == "no_uv":
        plane.data.uv_layers.remove(plane.data.uv_layers[0])
    else:
        twin = plane.copy()            # (sharing its mesh and material)
        twin.location.x += 6.0
        scene.collection.objects.link(twin)
        bpy.context.view_layer.update()   # (its matrix_world)
    baked, bake_warnings = bake_procedurals(scene)
    assert baked == 1
    assert any("'Sky'" in w and "Sky Texture" in w for w in bake_warnings), bake_warnings
    assert bake_procedurals(scene)[0] == 0            # the average is kept (same key)
    assert not [im for im in bpy.data.images if im.name.startswith("LC average ")]
    # (the temporary layout removed, the plane's own UV map active again)
    assert [u.name for u in plane.data.uv_layers] == ([] if case == "no_uv" else ["UVMap"])
    assert case == "no_uv" or (plane.data.uv_layers.active.name == "UVMap"
                               and plane.data.uv_layers["UVMap"].active_render)
    scene.render.engine = "LIGHTCUTS"
    scene.cycles.glossy_bounces = 0
    scene.lightcuts.spp = 1
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / f"lightcuts_sky_{case}.exr")
    engine = importlib.import_module(addon.__name__ + ".engine")
    engine.LAST_RENDER = {}
    bpy.ops.render.render(write_still=True)
    record = engine.LAST_RENDER
    assert record.get("error") is None, record.get("error")
    warnings = [m for level, m in record.get("reports", []) if level == 'WARNING']
    named = [w for w in warnings if "'Sky'" in w and "Sky Texture" in w and "'Color' of Diffuse BSDF" in w]
    assert len(named) == 1, warnings
    # and the pre-render bake's reason (render_init) is in the render's report
    why = "has no UV map" if case == "no_uv" else "used by 2 objects"
    assert [w for w in warnings if "'Sky'" in w and why in w and "not baked" in w], warnings
    assert not [im for im in bpy.data.images if im.name.startswith("LC bake ") and im.get("lightcuts_valid", False)]
    lc = record["scene"]
    noisy = lc.mat_names.index("Sky")
    assert "average over the material's objects" in named[0], named
    print(f"sky average ({case}) {lc.mat_diffuse[noisy]}, over the UV bake {over_uvs}")
    np.testing.assert_allclose(lc.mat_diffuse[noisy], over_uvs, rtol=0.01)
    assert np.abs(over_uvs - 0.8).max() > 0.1       # (the test can tell it from the socket's value)
