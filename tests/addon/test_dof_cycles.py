"""Depth of field against Cycles 5.0.1 (tests/data/make_dof_refs.py): the
matched point-light scene with the camera's Depth of Field at two apertures
(tests/data/dof_scenes.py), rendered by the Lightcuts engine with one
pixel-centre sample and LENS_SAMPLES lens samples per pixel: the mean
relative luminance error is <= 2% over the pixels in focus and over those
out of focus (blur radius from the thin-lens model at the pinhole depth:
< 0.5 px in focus, > 1 px out of focus), over the pixels brighter than 1%
of the mean. The image without depth of field differs from Cycles' by far
more out of focus (the test can fail)."""

import math
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import dof_scenes  # noqa: E402

LENS_SAMPLES = 64
MEAN_REL_ERR = 0.02
LUM = np.array([0.2126, 0.7152, 0.0722])


def _render(kind, dof=True):
    scene = dof_scenes.build_dof_scene(kind)
    scene.camera.data.dof.use_dof = dof
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.lens_samples = LENS_SAMPLES
    props.error = 0.0     # 3 lights: exact, so that only the camera is compared
    from blender_scenes import render_lightcuts
    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    return record


def _blur_radius_px(scene_lc, depth):
    """Thin-lens blur radius in pixels at view depth z: r |1/z - 1/f| on the
    image plane at unit distance, over its pixel size 2 tan(fov/2) / width."""
    r, f = scene_lc.camera_aperture_radius, scene_lc.camera_focus_distance
    pixel = 2 * math.tan(scene_lc.camera_fov / 2) / max(scene_lc.width, scene_lc.height)
    return r * np.abs(1 / depth - 1 / f) / pixel


@pytest.mark.parametrize("kind", dof_scenes.KINDS)
def test_depth_of_field_matches_cycles(addon, kind):
    path = os.path.join(DATA, f"cycles_dof_{kind}.exr")
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_dof_refs.py")
    ref = np.asarray(oiio.ImageBuf(path).get_pixels(oiio.FLOAT), np.float64)[..., :3]
    record = _render(kind)
    lc = record["scene"]
    assert lc.camera_aperture_radius > 0
    img = record["result"].radiance.astype(np.float64)
    assert record["stats"].samples == LENS_SAMPLES * lc.width * lc.height
    # the pinhole depth of each pixel (the core's Depth pass without the lens)
    import dataclasses
    from lightcuts_core.render import RenderSettings, render
    pinhole = dataclasses.replace(lc, camera_aperture_radius=0.0)
    depth = render(pinhole, RenderSettings(aovs=("depth",), error=0.0, processes=False)).aovs.depth[..., 0]
    blur = _blur_radius_px(lc, depth.astype(np.float64))
    y, yr = img @ LUM, ref @ LUM
    lit = yr > 0.01 * yr.mean()
    rel = np.abs(y - yr) / np.where(lit, yr, 1)
    sharp = _render(kind, dof=False)["result"].radiance.astype(np.float64) @ LUM
    rel_sharp = np.abs(sharp - yr) / np.where(lit, yr, 1)
    for label, mask in (("in focus", lit & (blur < 0.5)), ("out of focus", lit & (blur > 1.0))):
        err, err_sharp = rel[mask].mean(), rel_sharp[mask].mean()
        print(f"{kind} {label}: {mask.sum()} px, mean |rel err| {100 * err:.2f}% "
              f"(without depth of field {100 * err_sharp:.2f}%)")
        assert mask.sum() > 300, (label, mask.sum())
        assert err <= MEAN_REL_ERR, (kind, label, err)
        if label == "out of focus":
            assert err_sharp > 2 * MEAN_REL_ERR      # the blur is visible, and matched
    bias = (y[lit] - yr[lit]).sum() / yr[lit].sum()
    assert abs(bias) < 0.005, bias
