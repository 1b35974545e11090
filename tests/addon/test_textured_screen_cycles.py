"""Issue 13: "an emissive textured screen seen directly and in the mirror:
<= 3%, and no pixel brighter than Cycles' brightest by more than 10%".
tests/addon/textured_screen_scene.py (specular_scenes' screen with an image
texture times a Checker Texture as its Emission Color) rendered by the
Lightcuts engine (pixel-centre sampling, spp 1, the scene's Light Paths
limits) against tests/data/cycles_textured_screen.exr; also over the
screen's own pixels and its image in the mirror (reference luminance above
the lit room's brightest diffuse pixel: about 1.1)."""

import importlib
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units  # noqa: E402
import textured_screen_scene  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def test_textured_screen_seen_directly_and_in_the_mirror(addon, tmp_path):
    from tools.bench.cycles_reference import read_rgb
    path = os.path.join(DATA, "cycles_textured_screen.exr")
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_textured_screen_ref.py")
    ref = read_rgb(path)
    scene = textured_screen_scene.build_scene()
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.spp = 1
    scene.lightcuts.light_budget = 4096
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / "lightcuts_textured_screen.exr")
    engine = importlib.import_module(addon.__name__ + ".engine")
    engine.LAST_RENDER = {}
    bpy.ops.render.render(write_still=True)
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    warnings = [m for level, m in engine.LAST_RENDER.get("reports", []) if level == 'WARNING']
    img = read_rgb(scene.render.filepath)
    stats = check_units.compare(img, ref)
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    screen = yr > 1.2                      # the screen and its image in the mirror
    rel = np.abs(y[screen] - yr[screen]) / yr[screen]
    print(f"textured screen: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}%, "
          f"brightest {y.max():.4g} / Cycles {yr.max():.4g}; screen and its image {screen.sum()} px, mean |rel err| "
          f"{100 * rel.mean():.2f}%; warnings {warnings}")
    assert not any("not supported" in w for w in warnings), warnings
    assert engine.LAST_RENDER["scene"].mat_program, "the screen's emission varies per point"
    assert stats["pixels"] > 1000
    assert stats["mean_rel_err"] <= 0.03, stats
    assert y.max() <= 1.10 * yr.max(), (y.max(), yr.max())
    assert screen.sum() >= 100
    assert rel.mean() <= 0.03, rel.mean()
