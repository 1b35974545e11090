"""The Wireframe node in world units (node_programs "wireframe", Cycles'
svm/wireframe.h): 1 within Size / 2 of any edge of the point's triangle
(the distance to the edge's line, |e x d| / |e|), else 0; by hand on a
right triangle, whose edges are x = 0, y = 0 and x + y = 2. (Against
Cycles: the converter scene ``wireframe``.)"""

import numpy as np

from lightcuts_core import node_programs as sn


def _fac(points, size, triangles=True):
    points = np.asarray(points, np.float32)
    tri = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]], np.float32)
    up = np.tile(np.array([[0, 0, 1.0]], np.float32), (len(points), 1))
    fn = (lambda: np.repeat(tri[None], len(points), axis=0)) if triangles else None
    ctx = sn.Context(len(points), points, up, up, up, None, lambda name: None, triangles_fn=fn)
    return sn.OPS["wireframe"].fn(ctx, [size], {})[0]


def test_within_half_the_size_of_an_edge():
    s = np.sqrt(0.5)
    points = [(0.5, 0.09, 0), (0.5, 0.11, 0), (0.09, 1.0, 0), (0.11, 1.0, 0),
              (0.6 - 0.09 * s, 0.6 - 0.09 * s, 0), (0.6, 0.6, 0), (1.0 - 0.09 * s, 1.0 - 0.09 * s, 0)]
    # (the 5th point is 0.4 sqrt 2 + 0.09 from x + y = 2: 0.656; the last 0.09 from it)
    np.testing.assert_array_equal(_fac(points, [0.2]), [1, 0, 1, 0, 0, 0, 1])
    # a per-point Size
    np.testing.assert_array_equal(_fac(points[:2], [[0.3], [0.2]]), [1, 0])


def test_no_triangles_is_zero():
    np.testing.assert_array_equal(_fac([(0.0, 0.0, 0.0)], [0.2], triangles=False), [0])
