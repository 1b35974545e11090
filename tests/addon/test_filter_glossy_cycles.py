"""Filter Glossy (Light Paths > Caustics > Filter Glossy, blur_glossy)
against converged Cycles renders: the scene of filter_glossy_scenes.py (a
roughness-0.3 glossy floor reflecting a sharp metal plate, lamps, a lit
wall the plate shows; and its glass variant, the plate a smooth glass pane
before a lit checker wall, which Filter Glossy turns rough where the
floor's rays see it) rendered by the Lightcuts engine (pixel-centre
sampling, spp 1, 32 glossy samples, the scene's Light Paths settings) at
Filter Glossy 1 (Cycles' default) and 0 (off) against
tests/data/cycles_filter_glossy_<value>.exr (the glass plate's
cycles_filter_glossy_glass_<value>.exr; tests/data/make_filter_glossy_refs.py). Over the pixels whose reference
luminance exceeds 1% of the mean, the mean relative luminance error per
pixel and per 4x4 block (_block_error) is printed and bounded (the renders'
noise); the bias of the image and of the floor before the boxes (its lower
third, where Cycles' image changes most) are within BIAS and FLOOR_BIAS, and
smaller than those of the render that ignores the setting (rendered with
the other value).

    .venv/bin/python -m pytest -q -s tests/addon/test_filter_glossy_cycles.py
"""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units  # noqa: E402
import filter_glossy_scenes  # noqa: E402
from make_filter_glossy_refs import reference_name  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
# Measured (the test's print): both renders' per-pixel noise (Cycles' 4-10%
# rms at 4,096 spp, ours at spp 1 x 32 glossy samples) leaves 10-17% per
# 4x4 block; the biases are what Filter Glossy changes (2.6% of the image,
# 8% of the floor before the boxes).
BLOCK_ERR = 0.25
BIAS = 0.01
FLOOR_BIAS = 0.03
GLOSSY_SAMPLES = 32
BUDGET = 4096


def _reference(blur, plate="metal"):
    path = os.path.join(DATA, reference_name(blur, plate))
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_filter_glossy_refs.py --plate {plate}")
    from tools.bench.cycles_reference import read_rgb
    return read_rgb(path)


def _render(blur, tmp_path, plate="metal"):
    scene = filter_glossy_scenes.build_scene(blur, plate=plate)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = BUDGET
    props.seed = 0
    props.glossy_samples = GLOSSY_SAMPLES
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / f"lightcuts_filter_glossy_{plate}_{blur:g}.exr")
    bpy.ops.render.render(write_still=True)
    from lightcuts_addon import engine
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    assert not [m for level, m in engine.LAST_RENDER["reports"] if "Filter Glossy" in m]
    from tools.bench.cycles_reference import read_rgb
    return read_rgb(scene.render.filepath)


def _block_error(img, ref, size=4):
    """Mean relative error of the size x size blocks' summed luminance
    (blocks above 1% of the mean) and its bias: the per-pixel noise of both
    renders (Cycles' references: 4,096 spp of a scene of glossy-to-glossy
    paths, tests/data headers) averaged over 16 pixels."""
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    h, w = (y.shape[0] // size) * size, (y.shape[1] // size) * size
    by = y[:h, :w].reshape(h // size, size, w // size, size).sum((1, 3))
    br = yr[:h, :w].reshape(h // size, size, w // size, size).sum((1, 3))
    keep = br > 0.01 * br.mean()
    return float((np.abs(by - br)[keep] / br[keep]).mean()), float((by - br)[keep].sum() / br[keep].sum())


def _floor_bias(img, ref):
    """Relative difference of the summed luminance of the image's lower
    third (the floor before the boxes, where Filter Glossy changes Cycles'
    image most: it reflects the plate's reflections of the lamp)."""
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    rows = slice(2 * y.shape[0] // 3, None)
    return float((y[rows].sum() - yr[rows].sum()) / yr[rows].sum())


@pytest.mark.parametrize("plate", filter_glossy_scenes.PLATES)
def test_filter_glossy_matches_cycles(plate, addon, tmp_path):
    refs = {b: _reference(b, plate) for b in filter_glossy_scenes.BLUR_VALUES}
    ours = {b: _render(b, tmp_path, plate) for b in filter_glossy_scenes.BLUR_VALUES}
    pixel = {(b, r): check_units.compare(ours[b], refs[r]) for b in ours for r in refs}
    block = {(b, r): _block_error(ours[b], refs[r]) for b in ours for r in refs}
    floor = {(b, r): _floor_bias(ours[b], refs[r]) for b in ours for r in refs}

    def line(label, key):
        p, (m, bias) = pixel[key], block[key]
        print(f"{label}: per pixel {100 * p['mean_rel_err']:.2f}% (bias {100 * p['bias']:+.2f}%), "
              f"4x4 blocks {100 * m:.2f}%, the floor's bias {100 * floor[key]:+.2f}%")

    for b in ours:
        line(f"{plate}: Filter Glossy {b:g}", (b, b))
    line("Filter Glossy 1 ignored (rendered as 0)", (0.0, 1.0))
    line("Filter Glossy 0 rendered as 1", (1.0, 0.0))
    m, _ = _block_error(refs[0.0], refs[1.0])
    print(f"Cycles 0 against Cycles 1: 4x4 blocks {100 * m:.2f}%, bias {100 * pixel_bias(refs[0.0], refs[1.0]):+.2f}%, "
          f"the floor's {100 * _floor_bias(refs[0.0], refs[1.0]):+.2f}%")
    for b in ours:
        own, other = (b, b), (1.0 - b, b)           # (rendered with the other value: the setting ignored)
        assert pixel[own]["pixels"] > 1000
        assert block[own][0] <= BLOCK_ERR, (b, block[own])
        assert abs(pixel[own]["bias"]) <= BIAS and abs(floor[own]) <= FLOOR_BIAS, (b, pixel[own], floor[own])
        assert abs(pixel[own]["bias"]) < abs(pixel[other]["bias"]) and abs(floor[own]) < abs(floor[other])


def pixel_bias(img, ref):
    return check_units.compare(img, ref)["bias"]
