"""Cases shared by the bound tests (test_bounds.py: Walter's upper bounds;
test_lowerbounds.py: the shaft lower bounds): random unit vectors, lights
inside boxes, and the tiny far boxes on which both bounds must be tight."""

import numpy as np

from lightcuts_core.shading import ShadingPoints


def unit(rng, k):
    """(k, 3) float64 unit vectors, uniform on the sphere."""
    v = rng.normal(size=(k, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def lights_in_boxes(rng, bmin, bmax, k):
    """(P*K, 3) float32 positions inside the (P, 3) boxes, many on faces and
    corners."""
    p = bmin.shape[0]
    u = rng.random((p, k, 3))
    snap = rng.random((p, k, 3)) < 0.3
    u[snap] = np.round(u[snap])
    lo, hi = bmin[:, None].astype(np.float64), bmax[:, None].astype(np.float64)
    pos = (lo + u * (hi - lo)).astype(np.float32)
    return np.clip(pos, bmin[:, None], bmax[:, None]).reshape(-1, 3)


def tiny_far_boxes(rng, p, k=4):
    """p Lambert points at x = 0 with normal z (albedo 0.7), each facing a
    1 mm box 10 m away in a random upper-hemisphere direction d, with k
    lights in it: omni lights, and oriented lights facing back along -d.
    Returns (pts, d (p, 3) float64, bmin, bmax (p, 3) float32, lights)."""
    n = np.tile(np.float32([0, 0, 1]), (p, 1))
    pts = ShadingPoints(np.zeros((p, 3)), n, n, n, np.full((p, 3), 0.7), np.zeros((p, 3)),
                        np.ones(p))
    d = unit(rng, p)
    d[:, 2] = np.abs(d[:, 2]) + 0.2
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    c = d * 10
    bmin, bmax = (c - 5e-4).astype(np.float32), (c + 5e-4).astype(np.float32)
    pos = lights_in_boxes(rng, bmin, bmax, k)
    nl = np.repeat(-d, k, 0).astype(np.float32)
    lights = dict(omni_position=pos, omni_spot_axis=nl,
                  omni_spot_cos_half=np.full(k * p, -2, np.float32),
                  omni_spot_blend=np.zeros(k * p, np.float32),
                  oriented_position=pos, oriented_normal=nl)
    return pts, d, bmin, bmax, lights
