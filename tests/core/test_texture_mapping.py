"""A texture node's own TexMapping (lightcuts_core.texture_mapping)
against Cycles' own values: tests/data/cycles_noise_points.npz holds, for
1,600 hit positions of a tilted plane, the Color of a Noise (3D), Checker
or Voronoi (3D F1) Texture fed by the Position through its node's
texture_mapping (each case of TEXMAP_CASES in tests/data/make_noise_refs.py:
Point / Texture with translation, rotation and scale, Vector with remapped
axes and an ignored translation, Normal, a Texture of negative scale and
swapped axes), as Cycles 5.0.1 computed them (shader AOVs). The mapped
coordinates feed our native textures; they agree to float rounding."""

import json
import os

import numpy as np
import pytest

from lightcuts_core import noise, node_programs, texture_mapping, voronoi

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "cycles_noise_points.npz")

with np.load(DATA) as _d:
    CASES = json.loads(str(_d["texmap_cases"]))
    ARRAYS = {k: _d[k] for k in _d.files if "cases" not in k}


def _mapping(case):
    return texture_mapping.TextureMapping(tuple(case.get("translation", (0, 0, 0))), tuple(case.get("rotation", (0, 0, 0))),
                                          tuple(case.get("scale", (1, 1, 1))), case["type"],
                                          tuple(case.get("axes", ("X", "Y", "Z"))))


def _texture(case, co):
    n, inputs = len(co), case["inputs"]
    if case["node"] == "ShaderNodeTexNoise":
        return noise.tex_noise(co, np.zeros(n, np.float32), inputs.get("Scale", 5.0), inputs.get("Detail", 2.0),
                               0.5, 2.0, 0.0, 1.0, 0.0, 3, "FBM", True, True)[1]
    if case["node"] == "ShaderNodeTexVoronoi":
        return voronoi.tex_voronoi(co, np.zeros(n, np.float32), inputs.get("Scale", 5.0), 0.0, 0.5, 2.0, 1.0, 0.5,
                                   1.0, 3, "F1", "EUCLIDEAN", False)[1]
    ctx = type("Ctx", (), {"n": n})()
    return node_programs.OPS["tex_checker"].fn(ctx, [co, [0.8, 0.8, 0.8], [0.2, 0.2, 0.2], [inputs["Scale"]]], {})[0]


@pytest.mark.parametrize("name", sorted(CASES))
def test_texture_mapping_matches_cycles(name):
    case, ref = CASES[name], ARRAYS[f"texmap_{name}"]
    m = _mapping(case)
    assert not m.skip()
    co = texture_mapping.apply(m.matrix(), ARRAYS["P"], case["type"] == "NORMAL")
    ours = _texture(case, co)
    err = np.abs(ours - ref)
    if case["node"] == "ShaderNodeTexChecker":
        # (a point within float rounding of a square's edge may fall either side)
        assert np.mean(err.max(axis=1) > 1e-6) <= 0.002, float(np.mean(err.max(axis=1) > 1e-6))
    else:
        assert err.max() <= 2e-5, (name, float(err.max()))
    # (the mapping matters here: the unmapped texture is far from Cycles' values)
    unmapped = _texture(case, ARRAYS["P"])
    assert np.abs(unmapped - ref).mean() > 20 * max(err.mean(), 1e-4), (name, float(np.abs(unmapped - ref).mean()))
    assert ref.std(axis=0).max() > 0.05


def test_matrix_of_each_type():
    """The four types by hand: translation (1, 2, 3), a quarter turn about Z,
    scale (2, 1, 1), axes (X, Y, Z)."""
    args = ((1.0, 2.0, 3.0), (0.0, 0.0, np.pi / 2), (2.0, 1.0, 1.0))
    point = np.array([[1.0, 0.0, 0.0]], np.float32)
    got = {t: texture_mapping.apply(texture_mapping.TextureMapping(*args, t).matrix(), point, t == "NORMAL")[0]
           for t in texture_mapping.TYPES}
    np.testing.assert_allclose(got["POINT"], [1.0, 4.0, 3.0], atol=1e-6)      # T R S p: (2,0,0) -> (0,2,0) + t
    np.testing.assert_allclose(got["VECTOR"], [0.0, 2.0, 0.0], atol=1e-6)     # R S p
    np.testing.assert_allclose(got["TEXTURE"], [-1.0, 0.0, -3.0], atol=1e-6)  # S^-1 R^-1 (p - t) = S^-1 (-2, 0, -3)
    np.testing.assert_allclose(got["NORMAL"], [0.0, 1.0, 0.0], atol=1e-6)     # (R S)^-T p = R S^-1 p, normalised
    # axes: x' = z, y' = 0 (NONE), z' = x, at POINT identity otherwise
    swap = texture_mapping.TextureMapping(axes=("Z", "NONE", "X"))
    np.testing.assert_allclose(texture_mapping.apply(swap.matrix(), [[1.0, 2.0, 3.0]])[0], [3.0, 0.0, 1.0])
