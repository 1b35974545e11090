"""The Wave and Magic Textures (lightcuts_core.wave, .magic) against
Cycles' own values: tests/data/cycles_noise_points.npz holds, for 1,600
hit positions of a tilted plane, the Color output of each Wave and Magic
case of tests/data/make_noise_refs.py as Cycles 5.0.1 computed it (shader
AOVs, one sample per pixel): bands and rings in every direction, the sine,
saw and triangle profiles, Phase, Distortion through the fBM (fractional
Detail); Magic of Depth 0, 2, 5, 10. Ours agrees to float rounding: Wave
<= 1e-5 (n reaches about 60: a float ulp there is 4e-6; measured 3.8e-6),
Magic <= 2e-5 (each Depth round multiplies a sine's rounding by the
Distortion; measured 6e-6 at Depth 5, Distortion 2.2)."""

import json
import os

import numpy as np
import pytest

from lightcuts_core import magic, node_programs, wave

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "cycles_noise_points.npz")

with np.load(DATA) as _d:
    WAVES = json.loads(str(_d["wave_cases"]))
    MAGICS = json.loads(str(_d["magic_cases"]))
    ARRAYS = {k: _d[k] for k in _d.files if "cases" not in k}


def _wave(case, points):
    return wave.tex_wave(points, case.get("Scale", 5.0), case.get("Distortion", 0.0), case.get("Detail", 2.0),
                         case.get("Detail Scale", 1.0), case.get("Detail Roughness", 0.5),
                         case.get("Phase Offset", 0.0), case["wave_type"], case.get("bands_direction", "X"),
                         case.get("rings_direction", "X"), case["wave_profile"])


@pytest.mark.parametrize("name", sorted(WAVES))
def test_wave_texture_matches_cycles(name):
    ref = ARRAYS[f"wave_{name}"]
    fac = _wave(WAVES[name], ARRAYS["P"])
    assert fac.dtype == np.float32
    assert np.abs(fac - ref[:, 0]).max() <= 1e-5, float(np.abs(fac - ref[:, 0]).max())
    assert ref.std() > 0.1


@pytest.mark.parametrize("name", sorted(MAGICS))
def test_magic_texture_matches_cycles(name):
    case = MAGICS[name]
    colour, fac = magic.tex_magic(ARRAYS["P"], case["Scale"], case["Distortion"], case["turbulence_depth"])
    ref, ref_fac = ARRAYS[f"magic_{name}"], ARRAYS[f"magic_{name}:Fac"][:, 0]
    assert np.abs(colour - ref).max() <= 2e-5, float(np.abs(colour - ref).max())
    assert np.abs(fac - ref_fac).max() <= 2e-5
    assert ref.std() > 0.05


def test_node_program_ops_give_the_module_values():
    points = ARRAYS["P"][:64]
    ctx = type("Ctx", (), {"n": len(points)})()
    case = WAVES["rings_z_distorted"]
    args = [points, [case["Scale"]], [case["Distortion"]], [case["Detail"]], [case["Detail Scale"]],
            [case["Detail Roughness"]], [0.0]]
    params = {"wave_type": "RINGS", "bands_direction": "X", "rings_direction": "Z", "profile": "SIN"}
    colour, fac = node_programs.OPS["tex_wave"].fn(ctx, args, params)
    np.testing.assert_array_equal(fac, _wave(case, points))
    np.testing.assert_array_equal(colour, np.repeat(fac[:, None], 3, axis=1))
    case = MAGICS["depth_5"]
    colour, fac = node_programs.OPS["tex_magic"].fn(ctx, [points, [case["Scale"]], [case["Distortion"]]],
                                                   {"depth": 5})
    np.testing.assert_array_equal(colour, magic.tex_magic(points, case["Scale"], case["Distortion"], 5)[0])
