"""The single-point GGX bound's fast path (bounds._glossy_lobe,
bounds.ggx_fresnel_bound: the Fresnel bound column by column, its B, C, E
terms and the back cone skipped where the batch has none, the GGX rows read
from shading.ggx_columns, no Phong lobe where every row is GGX) against the
formulation before it (copied below), bit for bit: the float32 margins of
bounds.py are proved for these values, and the cuts and images must not move."""

import numpy as np
import pytest

from lightcuts_core import bounds, microfacet
from lightcuts_core.bounds import NodeTable, error_bound, upper_bound_mg
from lightcuts_core.shading import ShadingPoints, ggx_table
from test_bounds import random_boxes
from test_microfacet import ggx_points


# --- the formulation before (main 8b60e04), the reference ------------------

def old_fresnel_bound(t, cos_back_ub):
    c_lo, s5, g6 = bounds.fresnel_interval(cos_back_ub)
    a, b, cc, e = t[:, 2:5], t[:, 5:8], t[:, 8:11], t[:, 11:14]
    fd = bounds.fresnel_dielectric_ub(c_lo, t[:, 1])
    out = a + np.maximum(b, 0) * s5[:, None]
    out += np.maximum(cc, 0) * fd[:, None]
    out += np.maximum(-e, 0) * g6[:, None]
    out += np.float32(1e-6) * (np.abs(a) + np.abs(b) + np.abs(cc) + np.abs(e))
    return np.maximum(out, 0, out=out)


def old_glossy_lobe(points, rows, gi, c2, s, m2, widen=0.0):
    c2g = [np.take(v, gi) for v in c2]
    sg = [np.take(v, gi) for v in s]
    m2g = np.take(m2, gi)
    cos_lobe = bounds._cos_ub_cols(bounds._frame_cols(np.take(points.frame_mirror, rows, axis=0)), c2g, sg, m2g)
    cos_lobe *= bounds.LOBE_INFLATE
    np.minimum(cos_lobe, 1, out=cos_lobe)
    n = np.take(points.exponent, rows)
    lobe = bounds.powf(cos_lobe, n / (1 + n * np.float32(widen)) if widen > 0 else n)
    n = n + 2
    n *= bounds.INV_2PI
    lobe *= n
    spec = np.take(points.specular, rows, axis=0)
    ggx = points.ggx_lobe
    if ggx is None:
        return lobe, None, spec
    gsel = np.take(ggx, rows)
    if not gsel.any():
        return lobe, None, spec
    t = np.take(ggx_table(points), rows, axis=0)
    a2 = np.ascontiguousarray(t[:, 0])
    a2_hi = a2 + np.float32(0.5 * widen) if widen > 0 else None
    gg = np.flatnonzero(gsel)
    sel = [np.take(v, gg) for v in c2g], [np.take(v, gg) for v in sg], np.take(m2g, gg)
    cos_back = bounds._cos_ub_cols(bounds._frame_cols(np.take(points.frame_back, np.take(rows, gg), axis=0)), *sel)
    dist = t[:, 23]
    if dist.any():
        d = np.zeros(rows.shape[0], np.float32)
        d[gg] = bounds.distribution_d_bound(1 << np.take(dist, gg).astype(np.int64), np.take(cos_lobe, gg), cos_back,
                                            np.take(a2, gg), None if a2_hi is None else np.take(a2_hi, gg))
    else:
        d = bounds.ggx_d_bound(cos_lobe, a2, a2_hi)
    d *= t[:, 16]
    lobe[gsel] = 0
    d[~gsel] = 0
    spec[gg] = old_fresnel_bound(np.take(t, gg, axis=0), cos_back)
    return lobe, d, spec


# --- cases -----------------------------------------------------------------

# which Fresnel coefficients the points keep: every kind alone and mixed
# (A only is a Glossy BSDF's F = A: no term at all)
KEEP = {"A": (2,), "B": (5,), "C": (8,), "E": (11,), "AB": (2, 5), "ABE": (2, 5, 11), "AC": (2, 8),
        "all": (2, 5, 8, 11)}


def points_with(rng, p, keep, dists=None, all_ggx=False, phong=False):
    """ggx_points with only the Fresnel coefficient blocks ``keep`` (random
    signs, eta in [0.5, 5]: the monotone range and outside it), the
    distributions ``dists`` (None: GGX rows of 14 columns)."""
    pts = ggx_points(rng, p)
    g = np.zeros((p, 15), np.float32)
    g[:, :2] = pts.ggx[:, :2]
    if all_ggx:
        g[:, 0] = rng.uniform(0.05, 1.0, p) ** 4
    g[:, 1] = rng.uniform(0.5, 5.0, p)
    for k in keep:
        g[:, k:k + 3] = rng.uniform(-0.3, 1.2, (p, 3))
    lobe = g[:, 0] > 0
    g[~lobe, 2:14] = 0
    if dists is None:
        g = g[:, :14]
    else:
        g[:, microfacet.DIST_COLUMN] = rng.choice(np.asarray(dists), p)
    specular = np.abs(g[:, 2:5]) + np.abs(g[:, 5:8]) + np.abs(g[:, 8:11]) + 0.01
    exponent = np.zeros(p, np.float32)
    if phong:
        # a tenth Phong glossy points (no GGX lobe)
        ph = (~lobe) & (rng.random(p) < 0.5)
        exponent[ph] = rng.uniform(1, 200, ph.sum())
        specular[~lobe & ~ph] = 0
    else:
        specular[~lobe] = 0
    return ShadingPoints(pts.position, pts.normal, pts.normal, pts.wo, pts.diffuse, specular, exponent, ggx=g)


def bits(a):
    return np.ascontiguousarray(a, np.float32).view(np.uint32)


@pytest.mark.parametrize("keep", sorted(KEEP))
def test_fresnel_bound_equals_the_rows_of_three(keep):
    """ggx_fresnel_bound with the batch's terms (and with every term) ==
    the rows-of-3 formulation, bit for bit, on random tables and cones."""
    rng = np.random.default_rng(len(keep) * 7 + sum(KEEP[keep]))
    p = 5000
    t = np.zeros((p, 24), np.float32)
    t[:, 0] = rng.uniform(0.001, 1, p)
    t[:, 1] = rng.uniform(0.5, 5.0, p)
    for k in KEEP[keep]:
        t[:, k:k + 3] = rng.uniform(-0.3, 1.2, (p, 3))
        t[rng.random(p) < 0.2, k:k + 3] = 0
    cos_back = rng.uniform(-1, 1, p).astype(np.float32)
    cos_back[:50] = 1
    cos_back[50:100] = 0
    terms = tuple(bool(t[:, k:k + 3].any()) for k in (5, 8, 11))
    want = bits(old_fresnel_bound(t, cos_back))
    np.testing.assert_array_equal(bits(bounds.ggx_fresnel_bound(t, cos_back, terms)), want)
    np.testing.assert_array_equal(bits(bounds.ggx_fresnel_bound(t, cos_back)), want)
    if not any(terms):
        np.testing.assert_array_equal(bits(bounds.ggx_fresnel_bound(t, None, terms)), want)


CASES = [(keep, None, False, False) for keep in sorted(KEEP)] + [
    ("all", (microfacet.DIST_GGX, microfacet.DIST_BECKMANN, microfacet.DIST_ASHIKHMIN_SHIRLEY), False, False),
    ("A", (microfacet.DIST_GGX, microfacet.DIST_ASHIKHMIN_SHIRLEY), False, False),
    ("C", (microfacet.DIST_GGX_TRANSMISSION, microfacet.DIST_BECKMANN_TRANSMISSION), False, False),
    ("A", None, True, False), ("AB", None, True, False), ("A", None, False, True)]


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("kind", ["omni", "oriented", "directional"])
def test_point_bounds_equal_the_formulation_before(case, kind, monkeypatch):
    """error_bound and upper_bound_mg (widened lobes too, for directional
    lights) with the fast _glossy_lobe == with the one before, bit for bit:
    every Fresnel kind alone and mixed, every distribution, batches of GGX
    rows only and with Phong glossy points."""
    keep, dists, all_ggx, phong = CASES[case]
    rng = np.random.default_rng(100 + case)
    p = 3000
    pts = points_with(rng, p, KEEP[keep], dists, all_ggx, phong)
    bmin, bmax = random_boxes(rng, pts, directional=kind == "directional")
    intensity = rng.random((p, 3)).astype(np.float32)
    cone = (None, None)
    if kind == "oriented":
        axis = rng.normal(size=(p, 3))
        cone = ((axis / np.linalg.norm(axis, axis=1, keepdims=True)).astype(np.float32),
                rng.uniform(-1, 1, p).astype(np.float32))
    table = NodeTable(bmin, bmax, intensity, *cone)
    order = rng.permutation(p)
    widens = (0.0, 0.05) if kind == "directional" else (0.0,)
    fast = [(error_bound(kind, pts, order, table, order, widen=w),
             upper_bound_mg(kind, pts, None, bmin, bmax, *cone, widen=w)) for w in widens]
    monkeypatch.setattr(bounds, "_glossy_lobe", old_glossy_lobe)
    for (e, u), w in zip(fast, widens):
        np.testing.assert_array_equal(bits(e), bits(error_bound(kind, pts, order, table, order, widen=w)))
        np.testing.assert_array_equal(bits(u), bits(upper_bound_mg(kind, pts, None, bmin, bmax, *cone, widen=w)))
    assert np.isfinite(fast[0][0]).mean() > 0.5
