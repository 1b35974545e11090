"""The converter and procedural nodes of issue 13's section 1, and node
groups, against converged Cycles renders (tests/addon/converter_scenes.py;
references tests/data/cycles_conv_<kind>.exr, made by
tests/data/make_converter_refs.py): the Lightcuts engine renders the same
scene (spp 1 at the pixel centre, error 0.002) and each material's
pixels (over the pixels brighter than 1% of the mean) keep issue 13's
texture bounds: mean relative luminance error <= 1.5%, |bias| <= 0.5%;
every node is evaluated natively (no warning, nothing baked)."""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import converter_scenes  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
MEAN_REL_ERR = 0.015      # issue 13: a textured plane, <= 1.5%
MAX_BIAS = 0.005          # and bias <= 0.5%


# warnings a kind's export is expected to give (and only these): the
# Light Falloff names the places where the engine has no ray length
EXPECTED_WARNINGS = {"light_falloff": ("the ray length of Light Falloff",),
                     "shader_to_rgb": ("(ShaderNodeShaderToRGB) is EEVEE-only: Cycles ignores it",)}


def reference(kind):
    from tools.bench.cycles_reference import read_rgb
    path = os.path.join(DATA, f"cycles_conv_{kind}.exr")
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_converter_refs.py {kind}")
    return read_rgb(path)


def compare(img, ref, keep):
    """Mean relative luminance error and bias over the pixels of keep
    brighter than 1% of the reference's mean."""
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    mask = keep & (yr > 0.01 * yr.mean())
    return {"mean_rel_err": float(np.mean(np.abs(y[mask] - yr[mask]) / yr[mask])),
            "bias": float((y[mask] - yr[mask]).sum() / yr[mask].sum()), "pixels": int(mask.sum())}


def render_lightcuts(kind, tmp_path):
    from blender_scenes import render_exr_with_lightcuts
    return render_exr_with_lightcuts(converter_scenes.build_scene(kind), tmp_path / f"lightcuts_{kind}.exr", 0.002)


@pytest.mark.parametrize("kind", converter_scenes.KINDS)
def test_converter_nodes_match_cycles(kind, addon, tmp_path):
    img, record = render_lightcuts(kind, tmp_path)
    ref = reference(kind)
    warnings = [m for level, m in record.get("reports", []) if level == 'WARNING']
    # each plane's material by the columns either side of the image's middle
    # (the planes meet at x = 0, the camera's axis)
    cols = np.arange(img.shape[1])[None, :].repeat(img.shape[0], 0)
    halves = (cols < img.shape[1] // 2 - 1, cols > img.shape[1] // 2)
    stats = [compare(img, ref, half) for half in halves]
    print(f"{kind}: " + "; ".join(f"plane {k}: mean |rel err| {100 * s['mean_rel_err']:.3f}%, bias "
                                  f"{100 * s['bias']:+.3f}%, {s['pixels']} px" for k, s in enumerate(stats))
          + f"; warnings {warnings}")
    expected = EXPECTED_WARNINGS.get(kind, ())
    assert all(any(e in w for e in expected) for w in warnings), warnings
    assert all(any(e in w for w in warnings) for e in expected), warnings
    assert not [im.name for im in bpy.data.images if im.name.startswith("LC bake ")], "evaluated natively"
    for s in stats:
        assert s["pixels"] > 600
        assert s["mean_rel_err"] <= MEAN_REL_ERR, (kind, stats)
        assert abs(s["bias"]) <= MAX_BIAS, (kind, stats)
