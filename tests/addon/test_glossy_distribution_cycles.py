"""The Glossy BSDF's Beckmann and Ashikhmin-Shirley distributions against
converged Cycles renders (issue 13; lightcuts_core/microfacet.py's lobes).

distribution_scenes.py's floors (specular_scenes' glossy_floor, its Glossy
BSDF of each distribution at roughness 0.3 and 0.6, and a Metallic BSDF of
Beckmann at 0.45) rendered by the Lightcuts
engine as test_specular_cycles renders glossy_floor (pixel-centre sampling,
spp 1, light budget 4,096) but with Glossy Samples 128 (GLOSSY_SAMPLES: the
floor's light is its glossy bounce; at 32 its noise alone is 1.7-2.7%,
bias within 0.05%, tools/bench/bench_glossy_distribution.py) against tests/data/
cycles_dist_<distribution>_<roughness x 10>.exr (tests/data/
make_distribution_refs.py, 4,096 spp). Over the pixels whose reference
luminance exceeds 1% of the mean: mean relative luminance error <=
MEAN_REL_ERR, |bias| <= BIAS, no pixel brighter than Cycles' brightest by
more than 10%; and the export names no distribution in a warning.
"""

import importlib
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units  # noqa: E402
import distribution_scenes  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
MEAN_REL_ERR = 0.015
BIAS = 0.005
GLOSSY_SAMPLES = 128
SPIKE = 1.10


@pytest.mark.parametrize("distribution, rough", distribution_scenes.CASES)
def test_distribution_matches_cycles(distribution, rough, addon, tmp_path):
    path = os.path.join(DATA, distribution_scenes.reference_name(distribution, rough))
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_distribution_refs.py")
    from tools.bench.cycles_reference import read_rgb
    ref = read_rgb(path)
    scene = distribution_scenes.build_scene(distribution, rough)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp, props.light_budget, props.seed, props.glossy_samples = 1, 4096, 0, GLOSSY_SAMPLES
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / "lightcuts.exr")
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    last = engine.LAST_RENDER
    assert last.get("error") is None, last.get("error")
    assert not [r for r in last.get("reports", []) if "distribution" in str(r)], last.get("reports")
    img = read_rgb(scene.render.filepath)
    stats = check_units.compare(img, ref)
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    print(f"{distribution} {rough}: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, "
          f"bias {100 * stats['bias']:+.2f}%, {stats['pixels']} px")
    assert stats["pixels"] > 1000
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= BIAS, stats
    assert y.max() <= SPIKE * yr.max(), (y.max(), yr.max())
