"""The block bound's GGX part's fast path (blockcuts._ggx_group_bound: the
Fresnel bound column by column, its B, C, E terms and the cone of -wo
skipped where the blocks' points have none, shading.ggx_terms; the Phong
lobe bound formed only for blocks with a Phong lobe, _G_PHONG) against the
formulation before it (copied below), bit for bit: the float32 margins of
the block bound are proved for these values, and the cuts and images must
not move. Also the micro-benchmark's reference
(tools/bench/bench_block_bounds.py)."""

import numpy as np
import pytest

from lightcuts_core import blockcuts as bc
from lightcuts_core import microfacet
from lightcuts_core.bounds import NodeTable
from lightcuts_core.shading import ShadingPoints, ggx_terms
from test_bounds import random_boxes
from test_ggx_bound_fast import KEEP, bits, points_with
from test_microfacet import block_geometry


# --- the formulation before (main eaf6f9f), the reference ------------------

def old_group_upper_bound_mg(kind, rows, bbox_min, bbox_max, node_cone=None, min_d2=None, widen=0.0):
    """blockcuts.group_upper_bound_mg before the column-wise GGX part (main eaf6f9f)."""
    r = rows.shape[0]
    if kind == "directional":
        lo, hi = bbox_min, bbox_max  # unit directions towards the lights
    else:
        lo = bbox_min - rows[:, bc._G_PMAX]
        hi = bbox_max - rows[:, bc._G_PMIN]
    c = (lo + hi) * np.float32(0.5)
    h = (hi - lo) * np.float32(0.5)
    margin = bc._row_sum(np.abs(c) + h) * bc.BOX_MARGIN
    # Receiver cosine max(0, dot(n, wi)) for n in the block's normal cone.
    cos_recv = bc.emitter_cos_ub_framed(-c, h, margin, rows[:, bc._G_NFRAME].reshape(r, 3, 3),
                                     rows[:, bc._G_NCOS], rows[:, bc._G_NSIN])
    mat = rows[:, bc._G_DIFFUSE] * bc.INV_PI
    glossy = np.flatnonzero(rows[:, bc._G_GLOSSY])
    if glossy.size:
        gr = np.take(rows, glossy, axis=0)
        cos_lobe = bc.emitter_cos_ub_framed(-c[glossy], h[glossy], margin[glossy],
                                         gr[:, bc._G_MFRAME].reshape(-1, 3, 3), gr[:, bc._G_MCOS], gr[:, bc._G_MSIN])
        cos_lobe = np.minimum(cos_lobe * bc.LOBE_INFLATE, 1)
        # (n+2)/(2pi) c^n <= (n_max+2)/(2pi) c^n_min for c <= 1, n in [n_min, n_max]
        n_min = gr[:, bc._G_NMIN]
        if widen > 0:  # (directional lights' widened lobes: bounds._glossy_lobe)
            n_min = n_min / (1 + n_min * np.float32(widen))
        lobe = (gr[:, bc._G_NMAX] + 2) * bc.INV_2PI * np.power(cos_lobe, n_min)
        mat[glossy] += gr[:, bc._G_SPECULAR] * lobe[:, None]
    mat *= cos_recv[:, None]
    if glossy.size:
        g2 = np.flatnonzero(gr[:, bc._G_GGX] > 0)
        if g2.size:
            # GGX points: M <= K F_ub D_ub over the block's a2 range (bounds.ggx_d_bound;
            # the receiver cosine is in D G2 already); K F_ub <= max K A' + max K B+
            # (1-c_lo)^5 + max K C+ F_d_ub + max K (-E)+ g6 (bounds.ggx_fresnel_bound)
            # with c_lo over the block's cone of -wo; F_d_ub = 1 unless the points share eta
            a_lo = gr[g2, bc._G_AMIN]
            a_hi = gr[g2, bc._G_AMAX] + (np.float32(0.5 * widen) if widen > 0 else np.float32(0))
            gq = np.take(gr, g2, axis=0)
            gs = np.take(glossy, g2)
            cos_back = bc.emitter_cos_ub_framed(-c[gs], h[gs], margin[gs], gq[:, bc._G_BFRAME].reshape(-1, 3, 3),
                                             gq[:, bc._G_BCOS], gq[:, bc._G_BSIN])
            # (the max of the D bounds of the block's distributions, bounds.distribution_d_bound)
            d = bc.distribution_d_bound(gq[:, bc._G_DIST], cos_lobe[g2], cos_back, a_lo, a_hi)
            c_lo, s5, g6 = bc.fresnel_interval(cos_back)
            fd = bc.fresnel_dielectric_ub(c_lo, gq[:, bc._G_ETA])
            f = gq[:, bc._G_FA] + gq[:, bc._G_FB] * s5[:, None]
            f += gq[:, bc._G_FC] * fd[:, None]
            f += gq[:, bc._G_FE] * g6[:, None]
            np.maximum(f, 0, out=f)
            mat[gs] += f * d[:, None]
    if kind == "directional":
        return mat * bc.BOUND_INFLATE
    gap = np.maximum(np.maximum(lo, -hi), 0)
    d2 = bc._row_sum(gap * gap)
    if min_d2 is not None:
        d2 = np.maximum(d2, min_d2)
    inside = d2 <= 0
    geo = np.divide(bc.BOUND_INFLATE, d2, out=np.zeros_like(d2), where=~inside)
    if kind == "oriented":
        geo *= bc.emitter_cos_ub_framed(c, h, margin, node_cone[:, 0:9].reshape(r, 3, 3), node_cone[:, 9],
                                     node_cone[:, 10])
    out = mat * geo[:, None]
    if inside.any():
        out[inside] = np.where(mat[inside] > 0, np.float32(np.inf), np.float32(0))
    return out


# --- cases -----------------------------------------------------------------

CASES = [(keep, None, False) for keep in sorted(KEEP)] + [
    ("all", (microfacet.DIST_GGX, microfacet.DIST_BECKMANN, microfacet.DIST_ASHIKHMIN_SHIRLEY), False),
    ("A", (microfacet.DIST_GGX, microfacet.DIST_ASHIKHMIN_SHIRLEY), False),
    ("A", (microfacet.DIST_GGX, microfacet.DIST_BECKMANN), False),
    ("C", (microfacet.DIST_GGX_TRANSMISSION, microfacet.DIST_BECKMANN_TRANSMISSION), False),
    ("A", None, True), ("AB", None, True), ("all", None, True)]


def block_rows(rng, keep, dists, phong, b=1500, m=4):
    """Rows of _Groups.table of b blocks of m points with the Fresnel
    coefficients ``keep``, the distributions ``dists`` and (phong) Phong
    glossy points among them; blocks of mixed points and of GGX points only
    (every fourth block's points copied from its first point's material).
    Returns (rows (b, _G_COLS), the points, the blocks' centres (b,3))."""
    pts = points_with(rng, b * m, KEEP[keep], dists, phong=phong)
    centre, position, n, wo = block_geometry(rng, b, m)
    g, diffuse, specular, exponent = pts.ggx.copy(), pts.diffuse.copy(), pts.specular.copy(), pts.exponent.copy()
    same = np.repeat(np.arange(b) % 4 == 0, m)
    first = np.repeat(np.arange(b) * m, m)[same]
    for a in (g, diffuse, specular, exponent):
        a[same] = a[first]
    pts = ShadingPoints(position, n, n, wo, diffuse, specular, exponent, ggx=g)
    groups = bc._Groups(pts, np.arange(b * m))
    start = np.arange(0, b * m, m)
    groups.add(start, start + m, np.ones(b, np.int32), np.arange(b))
    return groups.table, pts, centre[::m]


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("kind", ["omni", "oriented", "directional"])
def test_block_bound_equals_the_formulation_before(case, kind):
    """group_upper_bound_mg with the points' terms and with every term ==
    the formulation before, bit for bit (widened lobes too, for directional
    lights): every Fresnel kind alone and mixed, every distribution, blocks
    with Phong glossy points and without."""
    keep, dists, phong = CASES[case]
    rng = np.random.default_rng(300 + case)
    rows, pts, centre = block_rows(rng, keep, dists, phong)
    b = rows.shape[0]
    one = ShadingPoints(centre, pts.normal[::4], pts.normal[::4], pts.wo[::4], np.zeros((b, 3)),
                        np.zeros((b, 3)), np.zeros(b))
    if kind == "directional":
        bmin, bmax = random_boxes(rng, one, directional=True)
    else:
        bmin, bmax = random_boxes(rng, one)
    cone = None
    if kind == "oriented":
        axis = rng.normal(size=(b, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        cone = NodeTable(bmin, bmax, np.ones((b, 3), np.float32), axis.astype(np.float32),
                         rng.uniform(-1, 1, b).astype(np.float32)).cone
    min_d2 = rng.uniform(0, 0.01, b).astype(np.float32) if kind == "omni" else None
    terms = ggx_terms(pts)
    assert terms == tuple(k in KEEP[keep] for k in (5, 8, 11))
    assert np.any(rows[:, bc._G_GGX] > 0) and (not phong or np.any(rows[:, bc._G_PHONG] > 0))
    for w in ((0.0, 0.05) if kind == "directional" else (0.0,)):
        want = old_group_upper_bound_mg(kind, rows, bmin, bmax, cone, min_d2, w)
        for t in (terms, None):
            got = bc.group_upper_bound_mg(kind, rows, bmin, bmax, cone, min_d2, w, t)
            np.testing.assert_array_equal(bits(got), bits(want))
        assert (np.isfinite(want) & (want > 0)).mean() > 0.3
