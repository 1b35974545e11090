"""Panoramic cameras against Cycles 5.0.1 (tests/data/make_pano_refs.py):
the point-light scene seen by an equirectangular camera (latitude and
longitude ranges, shift), an equidistant fisheye, an equisolid fisheye, a
lens-polynomial fisheye, a mirror ball, an equiangular cubemap face and a
central cylindrical camera (tests/data/pano_scenes.py: every type of
Blender 5.0.1), 64 x 48, one sample at the pixel
centre. Depth and Position equal Cycles' to float precision where both hit
the same object, the pixels without a ray and the sky are Cycles' (Depth
1e10, alpha with the film transparent), and the lit image matches Cycles'
(2,048 samples) within 2% mean relative luminance error; with depth of
field (pano_scenes.DOF: f/0.08, 5 blades, focus on BoxA) the equirectangular
and mirror-ball images (64 lens samples) match Cycles' (4,096 samples)
within 2%, and the pinhole image does not.

    .venv/bin/python -m pytest -q -s tests/addon/test_panoramic_cycles.py
"""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units
import pano_scenes
from test_passes import read_multilayer_exr

MEAN_REL_ERR = 0.02
LENS_SAMPLES = 64


def _render(kind, tmp_path, transparent, dof=False):
    scene = pano_scenes.build_pano_scene(kind, dof)
    scene.render.engine = "LIGHTCUTS"
    scene.render.film_transparent = transparent
    scene.lightcuts.spp = 1
    if dof:
        scene.lightcuts.lens_samples = LENS_SAMPLES
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    path = tmp_path / f"lightcuts_{kind}_{transparent}_{dof}.exr"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    from lightcuts_addon import engine
    record = engine.LAST_RENDER
    assert record["error"] is None, record["reports"]
    assert [m for level, m in record["reports"] if "anoram" in m or "amera" in m] == [], record["reports"]
    return read_multilayer_exr(path)


def _reference(kind, suffix=""):
    path = os.path.join(DATA, f"cycles_pano_{kind.lower()}{suffix}.exr")
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_pano_refs.py {kind}")
    return read_multilayer_exr(path)


def _pass(channels, name, chans):
    return np.stack([channels[f"ViewLayer.{name}.{c}"] for c in chans], axis=-1).astype(np.float64)


@pytest.mark.parametrize("kind", pano_scenes.KINDS)
def test_depth_and_position_equal_cycles(kind, addon, tmp_path):
    ours, cycles = _render(kind, tmp_path, True), _reference(kind, "_passes")
    depth, depth_c = _pass(ours, "Depth", "Z")[..., 0], _pass(cycles, "Depth", "Z")[..., 0]
    hit_c = depth_c < 1e9
    # misses (the sky, and pixels outside a fisheye's circle): Cycles' values, alpha as Cycles'
    np.testing.assert_array_equal(depth[~hit_c], depth_c[~hit_c])
    np.testing.assert_array_equal(_pass(ours, "Combined", "A"), _pass(cycles, "Combined", "A"))
    same = hit_c & (_pass(ours, "Object Index", "X") == _pass(cycles, "Object Index", "X"))[..., 0]
    assert same.sum() >= 0.995 * hit_c.sum() and hit_c.mean() > 0.15, (hit_c.sum(), same.sum())
    err_z = np.abs(depth - depth_c)[same]
    err_p = np.abs(_pass(ours, "Position", "XYZ") - _pass(cycles, "Position", "XYZ"))[same].max(axis=-1)
    no_ray = (_pass(cycles, "Combined", "A")[..., 0] == 1) & ~hit_c
    print(f"{kind}: Depth max |diff| {err_z.max():.3g} (99th pct {np.percentile(err_z, 99):.3g}), Position "
          f"{err_p.max():.3g} over {same.sum()} px; {no_ray.sum()} px without a ray")
    # float precision on depths of 1-8 m (the perspective pass test: max 1.5e-5)
    assert np.percentile(err_z, 99) <= 1e-4 and err_z.max() <= 1e-3
    assert np.percentile(err_p, 99) <= 5e-5 and err_p.max() <= 5e-4
    if kind in ("EQUIRECTANGULAR", "EQUIANGULAR_CUBEMAP_FACE", "CENTRAL_CYLINDRICAL"):
        assert no_ray.sum() == 0
    else:
        assert no_ray.sum() >= 100     # the corners outside the circle


@pytest.mark.parametrize("kind", pano_scenes.KINDS)
def test_lit_image_matches_cycles(kind, addon, tmp_path):
    ours, cycles = _render(kind, tmp_path, False), _reference(kind)
    img, ref = _pass(ours, "Combined", "RGB"), _pass(cycles, "Combined", "RGB")
    stats = check_units.compare(img, ref)
    print(f"{kind}: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, p95 {100 * stats['p95_rel_err']:.2f}%, "
          f"bias {100 * stats['bias']:+.2f}% over {stats['pixels']} px")
    assert stats["pixels"] > 500
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    # no light where Cycles traced nothing
    dark = ref.max(axis=-1) == 0
    assert np.all(img[dark] == 0)


@pytest.mark.parametrize("kind", pano_scenes.DOF_KINDS)
def test_depth_of_field_matches_cycles(kind, addon, tmp_path):
    ours, cycles = _render(kind, tmp_path, False, dof=True), _reference(kind, "_dof")
    img, ref = _pass(ours, "Combined", "RGB"), _pass(cycles, "Combined", "RGB")
    stats = check_units.compare(img, ref)
    pinhole = check_units.compare(_pass(_reference(kind), "Combined", "RGB"), ref)
    print(f"{kind} depth of field: mean |rel err| {100 * stats['mean_rel_err']:.2f}% "
          f"(p95 {100 * stats['p95_rel_err']:.2f}%), bias {100 * stats['bias']:+.2f}% over {stats['pixels']} px; "
          f"Cycles' pinhole image against it {100 * pinhole['mean_rel_err']:.2f}%")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert pinhole["mean_rel_err"] > 2 * stats["mean_rel_err"], pinhole   # (the blur is there)
