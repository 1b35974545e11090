"""The Light Falloff node (lightcuts_core.light_falloff, Cycles'
svm_node_light_falloff) by hand: Quadratic s, Linear s L, Constant s L^2,
each times L^2 / (smooth + L^2) for Smooth > 0; no ray (length 0): 0 but
Quadratic without Smooth; an infinite length keeps the unsmoothed values
(Cycles' isfinite test). Through the node_programs op: the ray length of
the points' path state. (Against Cycles: the converter scene
``light_falloff``.)"""

import numpy as np

from lightcuts_core import path_state
from lightcuts_core import node_programs as sn
from lightcuts_core.light_falloff import light_falloff


def test_outputs_by_hand():
    q, lin, c = light_falloff(np.array([2.0, 2.0, 0.5, 3.0]), np.array([0.0, 4.0, 0.0, 1.0]),
                              np.array([3.0, 2.0, 0.0, 0.0]))
    np.testing.assert_allclose(q, [2.0, 2.0 * 4 / 8, 0.5, 0.0], rtol=1e-6)
    np.testing.assert_allclose(lin, [6.0, 4.0 * 4 / 8, 0.0, 0.0], rtol=1e-6)
    np.testing.assert_allclose(c, [18.0, 8.0 * 4 / 8, 0.0, 0.0], rtol=1e-6)


def test_infinite_length_is_not_smoothed():
    q, lin, c = light_falloff(np.array([2.0]), np.array([5.0]), np.array([np.float32(3e38)]))
    assert q[0] == 2.0 and np.isinf(c[0])


def test_op_reads_the_path_ray_length():
    n = 3
    up = np.tile(np.array([[0, 0, 1.0]], np.float32), (n, 1))
    st = path_state.PathState.camera(n, ray_length=np.array([1.0, 2.0, 4.0], np.float32))
    ctx = sn.Context(n, up, up, up, up, None, lambda name: None, path=st)
    q, lin, c = sn.OPS["light_falloff"].fn(ctx, [[0.5], [0.0]], {})
    np.testing.assert_allclose(lin, [0.5, 1.0, 2.0])
    np.testing.assert_allclose(c, [0.5, 2.0, 8.0])
    # no ray length (mesh-light emission): 0 but Quadratic
    ctx = sn.Context(n, up, up, up, up, None, lambda name: None, path=path_state.PathState.emission(n))
    q, lin, c = sn.OPS["light_falloff"].fn(ctx, [[0.5], [0.0]], {})
    np.testing.assert_array_equal(q, [0.5] * 3)
    np.testing.assert_array_equal(lin, [0.0] * 3)
