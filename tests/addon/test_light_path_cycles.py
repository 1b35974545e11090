"""The Light Path node against converged Cycles renders (issue 13: nothing
unsupported is silent; lightcuts_core/path_state.py, docs/MATERIALS.md
"Light Path: the ray kinds").

The scenes of light_path_scenes.py (a camera-only emitter, a card
transparent to shadow rays only, boxes hidden from a mirror by Is Camera
Ray and Is Glossy Ray, Ray Depth / Glossy Depth colours seen directly and
in a mirror) rendered by the Lightcuts engine (pixel-centre sampling, spp
1, the scene's Light Paths limits) against tests/data/cycles_lpath_<kind>.exr
(tests/data/make_light_path_refs.py). Over the pixels whose reference
luminance exceeds 1% of the mean: mean relative luminance error <= 1.5%
and |bias| <= 0.5% (issue 13's texture bounds) for the scenes without a
mirror, <= 3% and no pixel brighter than Cycles' brightest by more than 10%
(its specular bounds) for the mirror ones; the node is evaluated, not
named as unsupported.
"""

import importlib
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units  # noqa: E402
import light_path_scenes  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
MIRROR_KINDS = ("mirror_hidden", "depth_colours")
MEAN_REL_ERR = 0.015      # issue 13: <= 1.5%
MAX_BIAS = 0.005          # and bias <= 0.5%
SPECULAR_MEAN_REL_ERR = 0.03   # issue 13's specular scenes: <= 3%
SPIKE = 1.10


def _reference(kind):
    path = os.path.join(DATA, f"cycles_lpath_{kind}.exr")
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_light_path_refs.py {kind}")
    from tools.bench.cycles_reference import read_rgb
    return read_rgb(path)


def render_lightcuts(kind, tmp_path, addon):
    """The engine's render of the scene (test_specular_cycles' settings:
    spp 1, 4,096 lights, seed 0, error 0.02) and its LAST_RENDER record."""
    scene = light_path_scenes.build_scene(kind)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = 4096
    props.seed = 0
    props.error = 0.02
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / f"lightcuts_{kind}.exr")
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    from tools.bench.cycles_reference import read_rgb
    return read_rgb(scene.render.filepath), engine.LAST_RENDER


@pytest.mark.parametrize("kind", light_path_scenes.KINDS)
def test_light_path_matches_cycles(kind, addon, tmp_path):
    ref = _reference(kind)
    img, last = render_lightcuts(kind, tmp_path, addon)
    warnings = [m for level, m in last.get("reports", []) if level == 'WARNING']
    stats = check_units.compare(img, ref)
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    print(f"{kind}: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%, "
          f"brightest {y.max():.4g} / Cycles {yr.max():.4g}, {stats['pixels']} px; warnings {warnings}")
    assert not [w for w in warnings if "Light Path" in w and "not supported" in w], warnings
    assert stats["pixels"] > 1000
    if kind in MIRROR_KINDS:
        assert stats["mean_rel_err"] <= SPECULAR_MEAN_REL_ERR, stats
        assert y.max() <= SPIKE * yr.max(), (y.max(), yr.max())
    else:
        assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
        assert abs(stats["bias"]) <= MAX_BIAS, stats
