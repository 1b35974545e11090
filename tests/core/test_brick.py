"""The Brick Texture (lightcuts_core.brick) against Cycles' own values:
tests/data/cycles_noise_points.npz holds, for 1,600 hit positions of a
tilted plane, the Color and Fac of each Brick case of
tests/data/make_noise_refs.py as Cycles 5.0.1 computed them (shader AOVs,
one sample per pixel): the defaults, Offset / Squash every 3rd / 2nd row
with a smooth mortar and Bias, a sharp mortar (Mortar Smooth 0). Ours
agrees to float rounding (<= 1e-6; measured at most 1.2e-7), mortar and
bricks alike."""

import json
import os

import numpy as np
import pytest

from lightcuts_core import brick, node_programs

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "cycles_noise_points.npz")

with np.load(DATA) as _d:
    _B = json.loads(str(_d["brick_cases"]))
    ARRAYS = {k: _d[k] for k in _d.files if "cases" not in k}
CASES, COLOURS = _B["cases"], {k: v[:3] for k, v in _B["colours"].items()}


def _ours(case, points):
    return brick.tex_brick(points, COLOURS["Color1"], COLOURS["Color2"], COLOURS["Mortar"], case.get("Scale", 5.0),
                           case.get("Mortar Size", 0.02), case.get("Mortar Smooth", 0.1), case.get("Bias", 0.0),
                           case.get("Brick Width", 0.5), case.get("Row Height", 0.25), case.get("offset", 0.5),
                           case.get("offset_frequency", 2), case.get("squash", 1.0), case.get("squash_frequency", 2))


@pytest.mark.parametrize("name", sorted(CASES))
def test_brick_texture_matches_cycles(name):
    colour, fac = _ours(CASES[name], ARRAYS["P"])
    ref, ref_fac = ARRAYS[f"brick_{name}"], ARRAYS[f"brick_{name}:Fac"][:, 0]
    assert np.abs(colour - ref).max() <= 1e-6, float(np.abs(colour - ref).max())
    assert np.abs(fac - ref_fac).max() <= 1e-6
    # (mortar and bricks both present, bricks of several tints)
    assert 0.1 < ref_fac.mean() < 0.9 and ref[ref_fac == 0].std(axis=0).max() > 0.05


def test_node_program_op_gives_the_module_values():
    points = ARRAYS["P"][:200]
    case = CASES["offset_squash"]
    args = [points, COLOURS["Color1"], COLOURS["Color2"], COLOURS["Mortar"], [case["Scale"]], [case["Mortar Size"]],
            [case["Mortar Smooth"]], [case["Bias"]], [case["Brick Width"]], [case["Row Height"]]]
    params = {"offset": case["offset"], "offset_frequency": case["offset_frequency"], "squash": case["squash"],
              "squash_frequency": case["squash_frequency"]}
    colour, fac = node_programs.OPS["tex_brick"].fn(type("Ctx", (), {"n": len(points)})(), args, params)
    want = _ours(case, points)
    np.testing.assert_array_equal(colour, want[0])
    np.testing.assert_array_equal(fac, want[1])
