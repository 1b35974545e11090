"""The Noise Texture (lightcuts_core.noise) against Cycles' own values:
tests/data/cycles_noise_points.npz holds, for 1,600 hit positions of a
tilted plane, the Color output of each case of
tests/data/make_noise_refs.py as Cycles 5.0.1 computed it (a shader AOV,
one sample per pixel, the hit's Position in another AOV), every
dimension 1D-4D, every fractal type, fractional Detail, Distortion,
Normalize on and off. Our float32 evaluation at the same positions agrees
to float rounding: |difference| <= 4e-6 (1e-5 relative on the unnormalised
sums, about 1 ulp of their magnitude per octave); with Distortion 3e-5
(the distorted coordinate's rounding, times the noise's gradient)."""

import json
import os

import numpy as np
import pytest

from lightcuts_core import noise, node_programs

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "cycles_noise_points.npz")


def _cases():
    with np.load(DATA) as d:
        return json.loads(str(d["cases"])), {k: d[k] for k in d.files if k != "cases"}


CASES, ARRAYS = _cases()


def _ours(case, points, color=True):
    w = points[:, case["w"]] if "w" in case else np.zeros(len(points), np.float32)
    return noise.tex_noise(points, w, case.get("Scale", 5.0), case.get("Detail", 2.0), case.get("Roughness", 0.5),
                           case.get("Lacunarity", 2.0), case.get("Offset", 0.0), case.get("Gain", 1.0),
                           case.get("Distortion", 0.0), int(case["dims"][0]), case["type"],
                           case.get("normalize", True), color)


@pytest.mark.parametrize("name", sorted(CASES))
def test_noise_texture_matches_cycles(name):
    case, points, ref = CASES[name], ARRAYS["P"], ARRAYS[name]
    fac, colour = _ours(case, points)
    assert colour.dtype == np.float32 and colour.shape == ref.shape
    np.testing.assert_array_equal(fac, colour[:, 0])                   # Fac = the Color's red
    tol = 3e-5 if case.get("Distortion", 0.0) else 4e-6 * np.maximum(1.0, np.abs(ref))
    assert np.all(np.abs(colour - ref) <= tol), (name, float(np.abs(colour - ref).max()))
    # (a varied pattern, not a constant that any formula could match)
    assert ref[:, 0].std() > 0.05


def test_fac_alone_is_the_colour_red():
    """Without the Color output only the value's fractal is evaluated: the same Fac."""
    case = CASES["hybrid_4d"]
    fac, colour = _ours(case, ARRAYS["P"], color=False)
    assert colour is None
    np.testing.assert_array_equal(fac, _ours(case, ARRAYS["P"])[0])


def test_per_point_settings_equal_the_constant_ones():
    """A linked (varying) Detail, Roughness, Distortion: each point as if its
    own values were the node's constants (two groups of points, two values)."""
    points = ARRAYS["P"]
    half = np.arange(len(points)) % 2 == 0
    for kind in noise.TYPES:
        settings = {"detail": (1.5, 3.2), "roughness": (0.4, 0.7), "distortion": (0.0, 0.5)}
        per_point = {k: np.where(half, a, b).astype(np.float32) for k, (a, b) in settings.items()}
        fac, _ = noise.tex_noise(points, 0.0, 2.0, per_point["detail"], per_point["roughness"], 2.0, 0.6, 1.7,
                                 per_point["distortion"], 3, kind, True, False)
        for j, rows in enumerate((half, ~half)):
            want, _ = noise.tex_noise(points[rows], 0.0, 2.0, settings["detail"][j], settings["roughness"][j], 2.0,
                                      0.6, 1.7, settings["distortion"][j], 3, kind, True, False)
            np.testing.assert_allclose(fac[rows], want, rtol=0, atol=1e-6, err_msg=kind)


def test_node_program_op_reads_its_settings():
    """The shader program's tex_noise op: the node's settings through
    registers and constants give the module's values."""
    case = CASES["ridged_3d"]
    points = ARRAYS["P"][:64]
    op = node_programs.Op("tex_noise", 0, [[0.0, 0.0, 0.0], [0.0], [case["Scale"]], [case["Detail"]],
                                          [case["Roughness"]], [2.0], [case["Offset"]], [case["Gain"]], [0.0]],
                         {"dimensions": 3, "type": case["type"], "normalize": True, "color": True})
    fn = node_programs.OPS["tex_noise"].fn
    args = [points] + op.args[1:]
    fac, colour = fn(type("Ctx", (), {"n": len(points)})(), args, op.params)
    np.testing.assert_array_equal(colour, _ours(case, points)[1])
