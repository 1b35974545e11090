"""A Sky Texture's sun disc as its own light (addon/bake_world.py splits it
off the world's map into lightcuts_core/sun_patch.py's patch) against
Cycles 5.0.1: tests/data/sky_sun_scenes.py, references
tests/data/sky_sun_<kind>.exr (tests/data/make_sky_sun_refs.py).

The engine renders through bpy.ops.render.render (the world baked in the
pre-render step, addon/bake.py render_init); each comparison prints its
figures (docs/MATERIALS.md, "World node graphs": before / after).
"""

import importlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import check_units
from blender_scenes import cycles_reference, read_rgb
import sky_sun_scenes

LUM = np.array([0.2126, 0.7152, 0.0722])
BUDGET = 4096
ERROR = 0.005
# Measured (docs/MATERIALS.md), before (the disc in the map) / now:
# floor_half 3.257%, -3.917% / 0.726%, -0.704% (the engine's cut error at
# 0.005 is within +-0.9%: test_world_env.py); seen and mirror, the disc's
# pixels 37.1%, -36.1% (799 pixels on the wrong side of the rim) / 0.011%,
# -0.001% (none), the sky 0.024%, -0.024%; glossy 4.570%, -4.158% /
# 0.181%, -0.009%.
FLOOR_MEAN_REL_ERR, FLOOR_BIAS = 0.015, 0.01
DISC_MEAN_REL_ERR, DISC_BIAS = 0.005, 0.002
SKY_MEAN_REL_ERR, SKY_BIAS = 0.005, 0.002
GLOSSY_MEAN_REL_ERR, GLOSSY_BIAS = 0.01, 0.005
# a pixel of the disc (the sky is ~4, the disc ~10^5)
DISC_LUMINANCE = 100.0


def _reference(kind):
    return cycles_reference(f"sky_sun_{kind}.exr", f"make_sky_sun_refs.py {kind}")


def _engine(kind, addon, tmp_path):
    scene = sky_sun_scenes.build_scene(kind)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = BUDGET
    props.seed = 0
    props.error = ERROR
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / f"lightcuts_sky_sun_{kind}.exr")
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    assert not [w for w in engine.LAST_RENDER.get("warnings", ()) if "sun disc" in w], engine.LAST_RENDER
    return scene, read_rgb(scene.render.filepath)


def _stats(kind, img, ref, what, mask):
    s = check_units.compare(img[mask][None], ref[mask][None])
    print(f"lightcuts sky_sun {kind} {what}: ratio {s['ratio']:.4f}, mean |rel err| {100 * s['mean_rel_err']:.3f}%, "
          f"bias {100 * s['bias']:+.3f}%, p95 {100 * s['p95_rel_err']:.2f}%, {s['pixels']} px")
    return s


def test_floor_lit_by_a_disc_between_texel_centres_as_cycles(addon, tmp_path):
    """The floor and boxes under the sky turned by half a map texel (the
    disc's centre between texel centres)."""
    scene, img = _engine("floor_half", addon, tmp_path)
    ref = _reference("floor_half")
    s = _stats("floor_half", img, ref, "all", np.ones(ref.shape[:2], bool))
    assert s["pixels"] > 1000
    assert s["mean_rel_err"] <= FLOOR_MEAN_REL_ERR and abs(s["bias"]) <= FLOOR_BIAS, s


@pytest.mark.parametrize("kind", ["seen", "mirror"])
def test_disc_seen_by_camera_and_mirror_rays_as_cycles(kind, addon, tmp_path):
    """The limb-darkened disc and the sky about it, seen directly (camera
    rays) and in a mirror (rays after a singular glossy bounce)."""
    scene, img = _engine(kind, addon, tmp_path)
    ref = _reference(kind)
    y_ref = ref @ LUM
    disc = y_ref > DISC_LUMINANCE
    assert 300 < disc.sum() < 600               # the 23-pixel-wide disc
    # (the pixels at the disc's rim: a pixel centre either side of Cycles' edge)
    edge = disc ^ (((img @ LUM) > DISC_LUMINANCE))
    print(f"sky_sun {kind}: {edge.sum()} pixels on the other side of the rim")
    assert edge.sum() <= 0.02 * disc.sum(), edge.sum()
    inner = disc & ~edge
    s = _stats(kind, img, ref, "disc", inner)
    assert s["mean_rel_err"] <= DISC_MEAN_REL_ERR and abs(s["bias"]) <= DISC_BIAS, s
    s = _stats(kind, img, ref, "sky", ~disc & ~edge)
    assert s["mean_rel_err"] <= SKY_MEAN_REL_ERR and abs(s["bias"]) <= SKY_BIAS, s


def test_glossy_highlight_of_the_disc_as_cycles(addon, tmp_path):
    """The sun's highlight on a roughness-0.15 Glossy floor (the disc's
    directional lights shade the lobe; the sky's map lights the rest)."""
    scene, img = _engine("glossy", addon, tmp_path)
    ref = _reference("glossy")
    s = _stats("glossy", img, ref, "all", np.ones(ref.shape[:2], bool))
    y_ref = ref @ LUM
    hot = y_ref > 0.1 * y_ref.max()
    _stats("glossy", img, ref, "highlight", hot)
    assert s["mean_rel_err"] <= GLOSSY_MEAN_REL_ERR and abs(s["bias"]) <= GLOSSY_BIAS, s
