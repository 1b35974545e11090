"""The Voronoi Texture (lightcuts_core.voronoi) against Cycles' own values:
tests/data/cycles_noise_points.npz holds, for 1,600 hit positions of a
tilted plane, the outputs of each Voronoi case of
tests/data/make_noise_refs.py as Cycles 5.0.1 computed them (shader AOVs,
one sample per pixel): F1, F2, Smooth F1, Distance to Edge and N-Sphere
Radius in 1D-4D, the four metrics, fractal Detail with Normalize, a linked
Smoothness. Cycles hashes 2D-4D cells with its integer PCG hash and 1D
cells with Jenkins' hash of the float bits (with the float hash in 2D-4D
too, the older voronoi.h, the 2D-4D cases differed by up to 1.3,
measured). Ours agrees to float rounding (<= 1e-6; measured at most
2.4e-7)."""

import json
import os

import numpy as np
import pytest

from lightcuts_core import node_programs, voronoi

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "cycles_noise_points.npz")
OUTPUTS = {"Distance": 0, "Color": 1, "Position": 2, "W": 3, "Radius": 4}


def _load():
    with np.load(DATA) as d:
        return json.loads(str(d["voronoi_cases"])), {k: d[k] for k in d.files if "cases" not in k}


CASES, ARRAYS = _load()


def _ours(case, points):
    w = points[:, case["w"]] if "w" in case else np.zeros(len(points), np.float32)
    smoothness = points[:, 0] if case.get("link_smoothness") else case.get("Smoothness", 1.0)
    return voronoi.tex_voronoi(points, w, case.get("Scale", 5.0), case.get("Detail", 0.0), case.get("Roughness", 0.5),
                               case.get("Lacunarity", 2.0), smoothness, case.get("Exponent", 0.5),
                               case.get("Randomness", 1.0), int(case["dims"][0]), case["feature"],
                               case.get("metric", voronoi.EUCLIDEAN), case.get("normalize", False))


@pytest.mark.parametrize("name", sorted(CASES))
def test_voronoi_texture_matches_cycles(name):
    case, points = CASES[name], ARRAYS["P"]
    outs = _ours(case, points)
    for output in case["outputs"]:
        ref = ARRAYS[f"{name}:{output}"]
        ours = outs[OUTPUTS[output]]
        ours = ours if ours.ndim == 2 else np.repeat(ours[:, None], 3, axis=1)   # (a float AOV: grey)
        assert ours.dtype == np.float32
        err = np.abs(ours - ref)
        assert err.max() <= 1e-6, (name, output, float(err.max()))
        assert ref.std() > 0.01, (name, output)          # (a varied pattern)


def test_unwritten_outputs_are_zero():
    """As Cycles' svm_voronoi_output: Distance to Edge writes only the
    Distance, N-Sphere Radius only the Radius, 3D F1 no W."""
    points = ARRAYS["P"][:100]
    d, c, p, w, r = voronoi.tex_voronoi(points, 0.0, 3.0, 0.0, 0.5, 2.0, 1.0, 0.5, 1.0, 3, voronoi.DISTANCE_TO_EDGE)
    assert not c.any() and not p.any() and not w.any() and not r.any() and d.any()
    d, c, p, w, r = voronoi.tex_voronoi(points, 0.0, 3.0, 0.0, 0.5, 2.0, 1.0, 0.5, 1.0, 3, voronoi.N_SPHERE_RADIUS)
    assert not d.any() and not c.any() and r.any()
    d, c, p, w, r = voronoi.tex_voronoi(points, 0.0, 3.0, 0.0, 0.5, 2.0, 1.0, 0.5, 1.0, 3, voronoi.F1)
    assert not w.any() and not r.any() and p.any()


def test_node_program_op_gives_the_module_outputs():
    case = CASES["f2_4d_fractal"]
    points = ARRAYS["P"][:64]
    args = [points, points[:, case["w"]], [case["Scale"]], [case["Detail"]], [0.5], [2.0], [1.0], [0.5],
            [case["Randomness"]]]
    params = {"dimensions": 4, "feature": case["feature"], "metric": "EUCLIDEAN", "normalize": False}
    got = node_programs.OPS["tex_voronoi"].fn(type("Ctx", (), {"n": len(points)})(), args, params)
    for a, b in zip(got, _ours(case, points)):
        np.testing.assert_array_equal(a, b)
