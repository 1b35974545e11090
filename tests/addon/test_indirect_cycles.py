"""Indirect light (issue 4) against Cycles with bounces, on the Cornell room.

The closed Cornell room of matched_scenes.build_cornell (96 x 72) is rendered
by engine 'LIGHTCUTS' with ``use_indirect = True`` and every other setting
at its default (error 0.02, light budget 4,096, automatic VPL budget
8 x 4,096 = about 33,000 VPLs, automatic clamp 2% of the scene diagonal,
4 bounces) and compared with tests/data/cycles_cornell.exr: Cycles with
4 diffuse bounces and the scene's Light Paths > Transparent 8 (Blender's
default, read by the engine too: bounce rays pass the area light), rendered
once by ``tests/data/make_cycles_refs.py cornell`` (its per-pixel noise
estimate is in the EXR header). Over the
pixels whose reference luminance exceeds 1% of the mean:

- the issue's target, mean relative luminance error <= 5%; the bias
  (sum diff / sum ref) and the share of the VPLs' light the clamp removes
  (``vpl_clamped_energy``) are printed, so the clamping bias is stated;
- Direct + Indirect passes (multilayer EXR, as Blender wrote them) add up
  to Combined;
- with ``use_indirect = False`` the image is clearly darker than Cycles with
  bounces: indirect light is about half of this room's light.
"""

import importlib
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")
pytest.importorskip("lightcuts_core.instant_radiosity")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units
import matched_scenes
from test_passes import read_multilayer_exr

REFERENCE = os.path.join(DATA, "cycles_cornell.exr")
MEAN_REL_ERR = 0.05          # the target against Cycles with bounces
# Direct light only / Cycles with 4 bounces, luminance over the compared
# pixels: measured 0.449 (the room is half lit by interreflection). Asserted
# with a wide margin either side: a render with no indirect light at all
# must be well below 0.6, and the direct light alone is not broken.
DIRECT_ONLY_RATIO = (0.35, 0.55)


def _reference():
    if not os.path.exists(REFERENCE):
        pytest.fail(f"{REFERENCE} is missing: run tests/data/make_cycles_refs.py cornell")
    inp = oiio.ImageInput.open(REFERENCE)
    spec = inp.spec()
    inp.close()
    ref = np.asarray(oiio.ImageBuf(REFERENCE).get_pixels(oiio.FLOAT), np.float64)[..., :3]
    return ref, spec.get_float_attribute("lightcuts:noise_rel", -1.0), spec.get_int_attribute("lightcuts:samples", -1)


def _rgb(channels, pass_name):
    keys = {c: [k for k in channels if k.endswith(f"{pass_name}.{c}")] for c in "RGB"}
    assert all(keys.values()), f"{pass_name} not in {sorted(channels)}"
    return np.stack([channels[keys[c][0]] for c in "RGB"], -1).astype(np.float64)


def _render(addon, path, use_indirect):
    scene = matched_scenes.build_cornell()
    scene.render.engine = "LIGHTCUTS"
    assert scene.render.engine == "LIGHTCUTS"
    scene.lightcuts.use_indirect = use_indirect
    vl = scene.view_layers[0].lightcuts
    vl.use_pass_direct = True
    vl.use_pass_indirect = True
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"   # before the file format (Blender 5.0)
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    record = engine.LAST_RENDER
    assert record.get("error") is None, record.get("reports")
    # the reference's Light Paths > Transparent (make_cycles_refs.py renders the scene's own)
    assert scene.cycles.transparent_max_bounces == matched_scenes.CORNELL_TRANSPARENT_BOUNCES
    assert not [m for _, m in record["reports"] if "Transparent" in m], record["reports"]
    assert os.path.exists(path)
    return record["stats"], read_multilayer_exr(path)


@pytest.fixture(scope="module")
def indirect_render(addon, tmp_path_factory):
    return _render(addon, tmp_path_factory.mktemp("gi") / "cornell_gi.exr", True)


@pytest.fixture(scope="module")
def direct_render(addon, tmp_path_factory):
    return _render(addon, tmp_path_factory.mktemp("direct") / "cornell_direct.exr", False)


def test_indirect_light_matches_cycles_with_bounces(indirect_render):
    stats, channels = indirect_render
    ref, noise, samples = _reference()
    img = _rgb(channels, "Combined")
    assert img.shape == ref.shape
    c = check_units.compare(img, ref)
    print(f"\ncornell GI vs Cycles ({samples} spp, noise {100 * noise:.2f}% rms per pixel): "
          f"mean |rel err| {100 * c['mean_rel_err']:.2f}%, bias {100 * c['bias']:+.2f}%, "
          f"p95 {100 * c['p95_rel_err']:.1f}%, ratio RGB "
          + " ".join(f"{r:.3f}" for r in c["ratio_rgb"])
          + f" | {stats.lights_direct} lights + {stats.vpls} VPLs, clamp {stats.vpl_clamp:.3f} m "
          f"removes {100 * stats.vpl_clamped_energy:.2f}% of the VPLs' light | cut mean "
          f"{stats.cut_mean:.1f}, {stats.time_total:.1f} s")
    assert stats.indirect and stats.vpls > 4096
    assert stats.indirect_bounces == matched_scenes.CORNELL_BOUNCES
    assert 0.0 <= stats.vpl_clamped_energy < 0.05
    assert c["pixels"] > 0.9 * img.shape[0] * img.shape[1]
    assert c["mean_rel_err"] <= MEAN_REL_ERR, c


def test_direct_plus_indirect_passes_add_up_to_combined(indirect_render):
    stats, channels = indirect_render
    combined = _rgb(channels, "Combined")
    direct = _rgb(channels, "Direct")
    indirect = _rgb(channels, "Indirect")
    np.testing.assert_allclose(direct + indirect, combined, rtol=1e-5, atol=1e-6)
    y = check_units.LUMINANCE
    share = float((indirect @ y).sum() / (combined @ y).sum())
    print(f"\nindirect share of the light: {100 * share:.1f}%")
    assert indirect.min() >= 0.0 and direct.min() >= 0.0
    assert 0.3 < share < 0.7          # measured 0.55


def test_direct_only_is_clearly_darker_than_cycles_with_bounces(direct_render):
    stats, channels = direct_render
    ref, _, _ = _reference()
    img = _rgb(channels, "Combined")
    c = check_units.compare(img, ref)
    print(f"\ncornell direct only / Cycles with bounces: ratio {c['ratio']:.3f}, bias {100 * c['bias']:+.1f}%")
    assert not stats.vpls
    np.testing.assert_array_equal(_rgb(channels, "Indirect"), 0.0)
    lo, hi = DIRECT_ONLY_RATIO
    assert lo < c["ratio"] < hi, c
