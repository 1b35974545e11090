"""The IES Texture on a surface (node_programs "tex_ies", Cycles'
svm_node_ies): Fac = Strength x the profile at the Vector's direction,
normalised first (v = acos(-d_z), h = atan2(d_x, d_y) + pi); beyond the
profile's last vertical angle 0. The profile's lookup itself is matched
against Cycles by the lights' IES tests (tests/addon/test_ies_cycles.py);
on a surface: the converter scene ``ies_texture``."""

import os

import numpy as np

from lightcuts_core import node_programs as sn
from lightcuts_core.ies import load_ies

HERE = os.path.dirname(os.path.abspath(__file__))


def test_fac_is_strength_times_the_profile_of_the_direction():
    profile = load_ies(os.path.join(HERE, "..", "data", "ies", "asymmetric_spot.ies"))
    params = {"h_angles": profile.h_angles.tolist(), "v_angles": profile.v_angles.tolist(),
              "intensity": profile.intensity.tolist()}
    # straight down (v = 0), 40 degrees off towards +x (h = atan2(x, y) + pi), sideways up (v > 90: 0)
    s = np.sin(np.radians(40.0))
    c = np.cos(np.radians(40.0))
    vectors = np.array([[0, 0, -3.0], [2 * s, 0, -2 * c], [0, 1.0, 0.2]], np.float32)
    up = np.tile(np.array([[0, 0, 1.0]], np.float32), (3, 1))
    ctx = sn.Context(3, up, up, up, up, None, lambda name: None)
    fac = sn.OPS["tex_ies"].fn(ctx, [vectors, [0.5]], params)[0]
    expected = 0.5 * profile.evaluate(vectors / np.linalg.norm(vectors, axis=1, keepdims=True))
    np.testing.assert_allclose(fac, expected, rtol=1e-6)
    assert fac[0] > 0 and fac[1] > 0 and fac[2] == 0
    assert abs(fac[0] - fac[1]) > 1e-3 * fac[0]         # (the direction is read)
