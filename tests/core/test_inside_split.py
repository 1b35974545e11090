"""The glossy rays split inside a rough dielectric near total internal
reflection (lightcuts_core/specular.py: INSIDE_SPLIT, _inside_reflection):
a path's later glossy bounce there takes INSIDE_SPLIT rays of weight 1/N
each, once per path; its expectation is the single ray's."""

import types

import numpy as np

from lightcuts_core import specular
from lightcuts_core.microfacet import GGX_COLUMNS, DIST_BECKMANN, DIST_COLUMN


def _glass_lobes(k, eta, rough, dist=0):
    """(k, GGX_COLUMNS) a rough glass's reflection lobe rows: a2 = rough^4,
    eta, F = F_d(c, eta) (C = 1), distribution dist."""
    ggx = np.zeros((k, GGX_COLUMNS), np.float32)
    ggx[:, 0] = rough ** 4
    ggx[:, 1] = eta
    ggx[:, 8:11] = 1.0
    ggx[:, DIST_COLUMN] = dist
    return ggx


def _inside_view(k, theta_deg, seed=1):
    """k hits on a face of normal +z seen from inside at theta_deg from the
    normal (azimuths random): d (k,3) the incoming directions, n (k,3)."""
    rng = np.random.default_rng(seed)
    th, ph = np.radians(theta_deg), rng.uniform(0, 2 * np.pi, k)
    wo = np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.full(k, np.cos(th))])
    return -wo, np.tile([0.0, 0.0, 1.0], (k, 1))


def _rays(k, split, boost, dist=0, theta=65.0):
    d, n = _inside_view(k, theta)
    return specular._glossy_rays(np.arange(k), split, np.arange(k, dtype=np.uint64) * 104729 + 11, d, n, n,
                                 _glass_lobes(k, 1 / 1.5, 0.3, dist), np.ones((k, 3)), 32, None, boost)


def _per_row(rays, k, theta=65.0):
    """Per hit (k,): the sum over its rays of weight x (wi.r)^8, r the
    mirror direction of its view (a sharp function of the direction, as a
    transmission lobe near the critical angle further on)."""
    rows, _, w, wi = rays[:4]
    d, n = _inside_view(k, theta)
    r = d - 2 * (d * n).sum(1, keepdims=True) * n
    return np.bincount(rows, w[:, 1] * np.maximum((wi * r[rows]).sum(1), 0) ** 8, minlength=k)


def test_the_split_rays_average_to_the_single_ray():
    """Beyond the critical angle (65 deg inside IOR 1.5): with the boost each
    hit of split level 1 takes INSIDE_SPLIT rays (j < INSIDE_SPLIT, level 2),
    and the mean of their summed weights over many hits equals the single
    ray's mean (the Russian roulette's, boost off) within 4 of their
    standard errors, GGX and Beckmann, weighted by a sharp function of the
    rays' directions (_per_row) or not; the split's per-hit spread of that
    function is less than half the single ray's (INSIDE_SPLIT stratified
    rays, 4)."""
    k = 4000
    for dist in (0, DIST_BECKMANN):
        one = _rays(k, np.ones(k, np.int8), None, dist)
        many = _rays(k, np.ones(k, np.int8), np.ones(k, bool), dist)
        assert np.all(one[5] == 1) and np.all(many[5] == 2)
        assert np.bincount(many[0], minlength=k).max() == specular.INSIDE_SPLIT
        assert many[1].max() == specular.INSIDE_SPLIT - 1 and one[1].max() == 0
        w1, w8 = (np.bincount(r[0], r[2][:, 1], minlength=k) for r in (one, many))
        s1, s8 = _per_row(one, k), _per_row(many, k)
        for a, b in ((w1, w8), (s1, s8)):
            err = 4 * np.hypot(a.std() / np.sqrt(k), b.std() / np.sqrt(k))
            assert abs(b.mean() - a.mean()) <= err, (dist, b.mean(), a.mean(), err)
        assert 0.5 < w8.mean() <= 1.0 + 1e-6 and 0.1 < s8.mean() < w8.mean()
        assert s8.std() < 0.5 * s1.std(), (s8.std(), s1.std())


def test_the_split_happens_once_per_path_and_not_at_the_first_bounce():
    """A hit whose path split inside already (level 2) takes one ray (level
    2 kept); one whose path has not split yet (level 0) takes the first
    bounce's N rays whether boosted or not (level 1)."""
    k = 200
    twice = _rays(k, np.full(k, 2, np.int8), np.ones(k, bool))
    assert np.bincount(twice[0], minlength=k).max() == 1 and np.all(twice[5] == 2)
    first = _rays(k, np.zeros(k, np.int8), np.ones(k, bool))
    plain = _rays(k, np.zeros(k, np.int8), None)
    assert np.bincount(first[0], minlength=k).max() == 32 and np.all(first[5] == 1)
    for a, b in zip(first, plain):
        np.testing.assert_array_equal(a, b)


def _hits(theta_deg, k=8, rough=0.3):
    d, n = _inside_view(k, theta_deg)
    points = types.SimpleNamespace(ggx=_glass_lobes(k, 1 / 1.5, rough), normal=n.astype(np.float32),
                                   wo=(-d).astype(np.float32))
    surf = types.SimpleNamespace(rough_transmission=np.ones((k, 3), np.float32))
    return points, surf


def test_inside_reflection_selects_the_hits_near_total_internal_reflection():
    """_inside_reflection: inside (not entering) a rough dielectric with
    F(n.wo) >= INSIDE_SPLIT_FRESNEL: beyond the critical angle (41.8 deg
    at IOR 1.5) yes, head-on (F = 0.04) no, entering no, a smooth
    dielectric (no rough transmission) no."""
    k = 8
    points, surf = _hits(65.0)
    assert specular._inside_reflection(points, surf, np.zeros(k, bool)).all()
    assert not specular._inside_reflection(points, surf, np.ones(k, bool)).any()
    points, surf = _hits(10.0)
    assert not specular._inside_reflection(points, surf, np.zeros(k, bool)).any()
    points, surf = _hits(65.0)
    surf.rough_transmission = np.zeros((k, 3), np.float32)
    assert not specular._inside_reflection(points, surf, np.zeros(k, bool)).any()
