"""The Gabor Texture (lightcuts_core.gabor) against Cycles' own values:
tests/data/cycles_noise_points.npz holds, for 1,600 hit positions of a
tilted plane, the Value, Phase and Intensity of each Gabor case of
tests/data/make_noise_refs.py as Cycles 5.0.1 computed them (shader AOVs,
one sample per pixel): 2D and 3D, anisotropic (a given 3D orientation),
isotropic and partly isotropic, low and high Frequency. Ours agrees to
float rounding (Value, Intensity <= 1e-6, measured <= 4.7e-7; the Phase,
an atan2 of the phasor, <= 5e-6, measured 2.2e-6)."""

import json
import os

import numpy as np
import pytest

from lightcuts_core import gabor, node_programs

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "cycles_noise_points.npz")

with np.load(DATA) as _d:
    CASES = json.loads(str(_d["gabor_cases"]))
    ARRAYS = {k: _d[k] for k in _d.files if "cases" not in k}
OUTPUTS = ("Value", "Phase", "Intensity")


def _settings(case):
    return (case.get("Scale", 5.0), case.get("Frequency", 2.0), case.get("Anisotropy", 1.0),
            case.get("Orientation 2D", np.pi / 4), case.get("Orientation 3D", (np.sqrt(2), np.sqrt(2), 0.0)),
            int(case["gabor_type"][0]))


@pytest.mark.parametrize("name", sorted(CASES))
def test_gabor_texture_matches_cycles(name):
    ours = gabor.tex_gabor(ARRAYS["P"], *_settings(CASES[name]))
    for out, key, tol in zip(ours, OUTPUTS, (1e-6, 5e-6, 1e-6)):
        ref = ARRAYS[f"gabor_{name}:{key}"][:, 0]
        assert out.dtype == np.float32
        assert np.abs(out - ref).max() <= tol, (name, key, float(np.abs(out - ref).max()))
        assert ref.std() > 0.03          # (a varied pattern)


def test_per_point_settings_equal_the_constant_ones():
    """A linked Anisotropy / Frequency (varying per point): each point as if
    its values were the node's constants."""
    points = ARRAYS["P"][:400]
    aniso = np.where(np.arange(400) % 2 == 0, 0.2, 0.9).astype(np.float32)
    freq = np.where(np.arange(400) % 3 == 0, 1.5, 2.5).astype(np.float32)
    for d in (2, 3):
        got = gabor.tex_gabor(points, 3.0, freq, aniso, 0.4, (0.2, 0.3, 0.9), d)
        for a in (0.2, 0.9):
            for f in (1.5, 2.5):
                sel = (aniso == np.float32(a)) & (freq == np.float32(f))
                want = gabor.tex_gabor(points[sel], 3.0, f, a, 0.4, (0.2, 0.3, 0.9), d)
                for g, w in zip(got, want):
                    np.testing.assert_array_equal(g[sel], w)


def test_node_program_op_gives_the_module_values():
    points = ARRAYS["P"][:300]
    case = CASES["3d_partial"]
    s = _settings(case)
    args = [points, [s[0]], [s[1]], [s[2]], [s[3]], list(s[4])]
    got = node_programs.OPS["tex_gabor"].fn(type("Ctx", (), {"n": len(points)})(), args, {"dimensions": 3})
    for g, w in zip(got, gabor.tex_gabor(points, *s)):
        np.testing.assert_array_equal(g, w)


def test_an_orientation_along_z_is_finite():
    """Cycles' azimuth of an orientation along +-Z is acos(0 / 0), NaN;
    here 0 (a pole's azimuth is arbitrary): finite, and the fully
    anisotropic noise (no turn) is unchanged by it."""
    points = ARRAYS["P"][:300]
    for z in (1.0, -1.0):
        out = gabor.tex_gabor(points, 3.0, 2.0, 0.5, 0.0, (0.0, 0.0, z), 3)
        assert all(np.isfinite(o).all() for o in out)
        assert out[0].std() > 0.03
    pole = gabor.tex_gabor(points, 3.0, 2.0, 1.0, 0.0, (0.0, 0.0, 1.0), 3)
    near = gabor.tex_gabor(points, 3.0, 2.0, 1.0, 0.0, (0.0, 1e-7, 1.0), 3)
    np.testing.assert_allclose(pole[0], near[0], atol=1e-5)
