"""Shadow catchers against Cycles 5.0.1 (tests/data/make_catcher_refs.py,
tests/data/catcher_scenes.py): the matched point-light scene with the
Floor a shadow catcher and the film transparent, rendered by the engine
into a multilayer EXR.

- Shadow Catcher pass off (Cycles' approximate shadow catcher): Combined
  holds the boxes over a transparent background and the floor's shadows
  as alpha. Composited over a grey backdrop (rgb + (1 - A) 0.5) its mean
  relative luminance error over the pixels Cycles covers (A > 0.02: the
  boxes and the shadows) is <= 3%, and so is the error of the shadows'
  alpha itself (floor pixels of A > 0.05).
- Shadow Catcher pass on: Combined is the matte (the boxes, alpha 1 there,
  0 elsewhere) and the pass the shadowed / unshadowed ratio of the floor;
  its mean relative error over the shadowed pixels (Cycles' pass < 0.98)
  is <= 3%.
The floor rendered as a normal object is far from both (the test can
fail: composited 12.8%, its alpha 1 on the shadows)."""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import catcher_scenes  # noqa: E402
from test_passes import read_multilayer_exr  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
MEAN_REL_ERR = 0.03
BACKDROP = 0.5


def _reference(name):
    path = os.path.join(DATA, name)
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_catcher_refs.py")
    return np.asarray(oiio.ImageBuf(path).get_pixels(oiio.FLOAT), np.float64)


def _render(scene, tmp_path, name):
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    path = tmp_path / f"{name}.exr"
    scene.render.filepath = str(path)
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.spp = 1
    bpy.ops.render.render(write_still=True)
    from lightcuts_addon import engine
    assert engine.LAST_RENDER["error"] is None, engine.LAST_RENDER["reports"]
    channels = read_multilayer_exr(path)

    def plane(pass_name, chans):
        return np.stack([channels[f"ViewLayer.{pass_name}.{c}"] for c in chans], -1).astype(np.float64)
    out = {"Combined": plane("Combined", "RGBA"), "record": engine.LAST_RENDER}
    if any(k.startswith("ViewLayer.Shadow Catcher.") for k in channels):
        out["Shadow Catcher"] = plane("Shadow Catcher", "RGB")
    return out


def _composite(rgba):
    """(H,W) luminance of RGBA (premultiplied) over a grey backdrop."""
    return (rgba[..., :3] + (1 - rgba[..., 3:4]) * BACKDROP) @ LUMINANCE


def _rel(a, b, mask):
    return float(np.mean(np.abs(a[mask] - b[mask]) / np.abs(b[mask])))


def test_approximate_shadow_catcher_matches_cycles(addon, tmp_path):
    ref = _reference("cycles_catcher.exr")
    out = _render(catcher_scenes.build(), tmp_path, "approximate")
    assert not [m for level, m in out["record"]["reports"] if "Catcher" in m], out["record"]["reports"]
    got = out["Combined"]
    covered = ref[..., 3] > 0.02
    comp = _rel(_composite(got), _composite(ref), covered)
    shadow = covered & (ref[..., :3].max(-1) == 0) & (ref[..., 3] > 0.05)   # (floor pixels: no box)
    alpha_err = _rel(got[..., 3], ref[..., 3], shadow)
    bias = float(np.mean(got[..., 3][shadow] - ref[..., 3][shadow]) / np.mean(ref[..., 3][shadow]))
    # the floor as a normal object (the catcher ignored)
    scene = catcher_scenes.build()
    bpy.data.objects["Floor"].is_shadow_catcher = False
    plain = _render(scene, tmp_path, "plain")["Combined"]
    plain_comp = _rel(_composite(plain), _composite(ref), covered)
    plain_alpha = _rel(plain[..., 3], ref[..., 3], shadow)
    print(f"approximate: composited mean |rel err| {100 * comp:.2f}% over {covered.sum()} px; shadow alpha "
          f"{100 * alpha_err:.2f}% (bias {100 * bias:+.2f}%) over {shadow.sum()} px; the floor as a normal "
          f"object: composited {100 * plain_comp:.1f}%, alpha {100 * plain_alpha:.0f}%")
    assert shadow.sum() > 100
    assert comp <= MEAN_REL_ERR
    assert alpha_err <= MEAN_REL_ERR
    assert plain_comp > 3 * MEAN_REL_ERR and plain_alpha > 10 * MEAN_REL_ERR
    # the background stays transparent, the boxes opaque
    np.testing.assert_array_equal(got[..., 3][ref[..., 3] == 0] < 0.02, True)


def test_shadow_catcher_pass_matches_cycles(addon, tmp_path):
    ref = _reference("cycles_catcher_pass.exr")
    out = _render(catcher_scenes.build(pass_on=True), tmp_path, "pass")
    assert "Shadow Catcher" in out, "the Shadow Catcher pass was not written"
    matte, ratio = out["Combined"], out["Shadow Catcher"]
    ref_matte, ref_ratio = ref[..., :4], ref[..., 4:7]
    # the matte: the boxes where Cycles has them (alpha 1), transparent elsewhere
    agree = np.abs(matte[..., 3] - ref_matte[..., 3]) < 0.02
    assert agree.mean() >= 0.99, agree.size - agree.sum()
    boxes = ref_matte[..., 3] > 0.98
    box_err = _rel(matte[..., :3] @ LUMINANCE, ref_matte[..., :3] @ LUMINANCE, boxes)
    shadowed = (ref_ratio @ LUMINANCE < 0.98) & (ref_matte[..., 3] < 0.02)
    err = _rel(ratio @ LUMINANCE, ref_ratio @ LUMINANCE, shadowed)
    lit = (ref_ratio @ LUMINANCE >= 0.98)
    print(f"pass: Shadow Catcher mean |rel err| {100 * err:.2f}% over {shadowed.sum()} shadowed px; the matte's "
          f"alpha agrees on {agree.mean():.4f}, its boxes {100 * box_err:.2f}%; unshadowed px max |1 - pass| "
          f"{np.abs(ratio[lit] - 1).max():.4f}")
    assert shadowed.sum() > 100
    assert err <= MEAN_REL_ERR
    assert box_err <= 0.02
    np.testing.assert_allclose(ratio[lit & (ref_matte[..., 3] < 0.02)], 1.0, atol=0.05)


def test_opaque_film_darkens_the_world_behind_the_catcher_as_cycles(addon, tmp_path):
    """The film opaque under a blue-grey world that lights the scene too:
    Cycles writes the matte plus the world behind the catcher times (1 -
    the approximate alpha), alpha 1; Lightcuts' Combined matches within 3%
    mean over every pixel, and on the shadowed floor (luminance below 97%
    of the world's) within 3%; the floor as a normal object is far off."""
    ref = _reference("cycles_catcher_opaque.exr")
    got = _render(catcher_scenes.build(opaque=True), tmp_path, "opaque")["Combined"]
    np.testing.assert_array_equal(got[..., 3], 1.0)
    y, yr = got[..., :3] @ LUMINANCE, ref[..., :3] @ LUMINANCE
    every = yr > 0.01 * yr.mean()
    world = np.array(catcher_scenes.WORLD) @ LUMINANCE
    shadow = yr < 0.97 * world
    shadow &= np.abs(ref[..., :3] / np.array(catcher_scenes.WORLD) - (ref[..., :3] @ LUMINANCE / world)[..., None]
                     ).max(-1) < 0.01      # (the world's hue, darkened: floor pixels, no box)
    scene = catcher_scenes.build(opaque=True)
    bpy.data.objects["Floor"].is_shadow_catcher = False
    plain = _render(scene, tmp_path, "opaque_plain")["Combined"][..., :3] @ LUMINANCE
    err, err_shadow, err_plain = _rel(y, yr, every), _rel(y, yr, shadow), _rel(plain, yr, shadow)
    print(f"opaque: mean |rel err| {100 * err:.2f}% over {every.sum()} px, the shadowed floor {100 * err_shadow:.2f}% "
          f"over {shadow.sum()} px; the floor as a normal object {100 * err_plain:.1f}% there")
    assert shadow.sum() > 100
    assert err <= MEAN_REL_ERR and err_shadow <= MEAN_REL_ERR
    assert err_plain > 3 * MEAN_REL_ERR
