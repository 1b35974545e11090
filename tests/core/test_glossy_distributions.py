"""The Beckmann and Ashikhmin-Shirley lobes (issue 13: the Glossy BSDF's
distribution menu, the Metallic BSDF's Beckmann; lightcuts_core/microfacet.py,
shading.ggx_mg, bounds.distribution_d_bound):

- ggx_mg of Beckmann and Ashikhmin-Shirley rows equals an independent
  float64 evaluation of Cycles 5.0.1's closures (bsdf_microfacet.h bsdf_D /
  bsdf_lambda of Beckmann, bsdf_ashikhmin_shirley.h's eval);
- beckmann_d_bound >= D over its interval (D is not monotone for a2 > 1/2);
- the per-pair bounds (omni, oriented, directional, widened sky lobes) and
  the block bounds (blocks mixing the three distributions) are >= the exact
  M*G of every sampled light of a node;
- the glossy bounce's estimator (sample_lobe, lobe_reflection_weight)
  integrates each lobe (the mean weight against quadrature);
- Lightcuts at error 0 equals the exact reference on a room of Beckmann and
  Ashikhmin-Shirley materials (per-pixel and block cuts).
"""

import math

import numpy as np
import pytest

from lightcuts_core import microfacet, node_programs as sn, testscenes
from lightcuts_core.bounds import beckmann_d_bound
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.shading import ShadingPoints, eval_mg, ggx_mg, ggx_table
from cut_bounds import assert_within_cut_bound
from test_bounds import K, unit
from test_microfacet import (block_geometry, check_block_bound, check_directional_bound, check_omni_and_oriented_bounds,
                             check_sampled_against_quadrature, ggx_points, lobe_quadrature, sampled_reflections)

P = 12000
B, AS = microfacet.DIST_BECKMANN, microfacet.DIST_ASHIKHMIN_SHIRLEY


def lobe_points(rng, p, far=False, dists=(B, AS)):
    """ggx_points with each lobe's distribution drawn from dists."""
    pts = ggx_points(rng, p, far)
    g = np.zeros((p, microfacet.GGX_COLUMNS), np.float32)
    g[:, :14] = pts.ggx
    g[:, microfacet.DIST_COLUMN] = rng.choice(np.asarray(dists), p)
    return ShadingPoints(pts.position, pts.normal, pts.geo_normal, pts.wo, pts.diffuse, pts.specular,
                         pts.exponent, ggx=g)


def cycles_lobe(n, wo, wi, a2, dist, eta, a, b, c, e):
    """Independent float64 M (R,3) of Cycles' Beckmann (F D G2 / (4 n.wo),
    the rational Lambda) and Ashikhmin-Shirley (F n.wi norm (n.h)^e pump)
    closures; 0 unless n.wi > 0 and n.wo > 1e-4."""
    n, wo, wi = (np.asarray(x, np.float64) for x in (n, wo, wi))
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    cos_h = np.sum(n * h, 1)
    co, ci = np.sum(n * wo, 1), np.sum(n * wi, 1)
    c2 = np.minimum(cos_h ** 2, 1)
    d = np.exp(-(1 - c2) / (c2 * a2)) / (math.pi * a2 * c2 ** 2)

    def lam(cos):
        x = a2 * np.maximum(1 / np.maximum(cos, 1e-300) ** 2 - 1, 0)
        q = 1 / np.sqrt(np.maximum(x, 1e-300))
        return np.where(x < 0.39, 0, (1 - 1.259 * q + 0.396 * q * q) / (3.535 * q + 2.181 * q * q))

    beck = d / (1 + lam(co) + lam(ci)) / (4 * co)
    ex = 2 / a2 - 2
    hi = np.maximum(np.abs(np.sum(h * wi, 1)), 1e-6)
    pump = 1 / np.maximum(1e-6, hi * np.maximum(np.maximum(ci, 1e-6), np.maximum(co, 1e-6)))
    ash = np.maximum(ci, 1e-6) * (ex + 1) / (8 * math.pi) * np.maximum(cos_h, 1e-6) ** ex * pump
    scalar = np.where(dist == B, beck, ash)
    cvh = np.clip(np.sum(wi * h, 1), 0, 1)
    f = a + b * ((1 - cvh) ** 5)[:, None] + c * microfacet.fresnel_dielectric(cvh, eta)[:, None]
    f = np.maximum(f - e * (cvh * (1 - cvh) ** 6)[:, None], 0)
    return np.where(((ci > 0) & (co > 1e-4))[:, None], f * scalar[:, None], 0)


@pytest.mark.parametrize("dist", [B, AS])
def test_lobes_match_cycles_closures(dist):
    rng = np.random.default_rng(40 + dist)
    pts = lobe_points(rng, 20000, dists=(dist,))
    wi = unit(rng, 20000).astype(np.float32)
    near = rng.random(20000) < 0.5
    r = pts.mirror + 0.05 * rng.normal(size=(20000, 3))
    wi[near] = (r / np.linalg.norm(r, axis=1, keepdims=True))[near]
    g = pts.ggx_lobe & (pts.ggx[:, 0] >= np.float32(0.1) ** 4)
    t = ggx_table(pts)[g]
    ci = np.maximum(np.sum(pts.normal[g] * wi[g], 1), 0).astype(np.float32)
    got = ggx_mg(t, pts.normal[g], pts.wo[g], wi[g, 0].copy(), wi[g, 1].copy(), wi[g, 2].copy(), ci)
    gg = pts.ggx[g].astype(np.float64)
    want = cycles_lobe(pts.normal[g], pts.wo[g], wi[g], gg[:, 0], dist, gg[:, 1], gg[:, 2:5], gg[:, 5:8],
                       gg[:, 8:11], gg[:, 11:14])
    scale = np.maximum(want, 1e-3 * want.max())
    assert np.max(np.abs(got - want) / scale) < 2e-3
    assert (want > 0).mean() > 0.3
    # and through eval_mg (directional lights: material_term), diffuse included
    mg, _, _ = eval_mg("directional", pts, None, {"directional_direction": wi}, np.arange(20000))
    diff = pts.diffuse / np.pi * np.maximum(np.sum(pts.normal * wi, 1), 0)[:, None]
    np.testing.assert_allclose(mg[g], diff[g] + got, rtol=1e-5, atol=1e-7)
    # not GGX: the same rows as GGX differ
    ggx_rows = ShadingPoints(pts.position, pts.normal, pts.geo_normal, pts.wo, pts.diffuse, pts.specular,
                             pts.exponent, ggx=pts.ggx[:, :14])
    mg_ggx, _, _ = eval_mg("directional", ggx_rows, None, {"directional_direction": wi}, np.arange(20000))
    assert np.median(np.abs(mg_ggx[g] - mg[g]).max(1) / np.maximum(mg[g].max(1), 1e-12)) > 0.01


def test_beckmann_d_bound_holds_on_its_interval():
    """beckmann_d_bound(cos_ub, lo, hi) >= D(theta_h, a2) for every theta_h
    of at least half the angle acos(cos_ub) and a2 in [lo, hi], a2 up to 2
    (D rises off the normal for a2 > 1/2; widened sky lobes exceed 1)."""
    rng = np.random.default_rng(9)
    r = 20000
    cos_ub = rng.uniform(-1, 1, r).astype(np.float32)
    cos_ub[: r // 10] = 1
    lo = (rng.uniform(0.05, 1.0, r) ** 4).astype(np.float32)
    hi = np.where(rng.random(r) < 0.5, lo, lo + rng.uniform(0, 1.5, r)).astype(np.float32)
    bound = beckmann_d_bound(cos_ub, lo, hi)
    theta_min = 0.5 * np.arccos(np.clip(cos_ub.astype(np.float64), -1, 1))
    for _ in range(20):
        th = theta_min + (np.pi / 2 - theta_min) * rng.random(r) ** 3
        a2 = lo + (hi - lo) * rng.random(r)
        d = microfacet.d_beckmann(a2.astype(np.float64), np.cos(th))
        assert np.all(d <= bound), np.max(d / bound)
    # tight where the interval is a point at the normal
    one = beckmann_d_bound(np.ones(4, np.float32), np.full(4, 0.3, np.float32))
    np.testing.assert_allclose(one, 1 / (math.pi * 0.3), rtol=1e-3)


@pytest.mark.parametrize("round_", range(2))
def test_omni_and_oriented_bounds_are_conservative(round_):
    rng = np.random.default_rng(800 + round_)
    check_omni_and_oriented_bounds(rng, lobe_points(rng, P, far=round_ == 1))


@pytest.mark.parametrize("widen", [0.0, 8 * (4 * math.pi / 4096) / (2 * math.pi)])
def test_directional_bound_is_conservative(widen):
    rng = np.random.default_rng(900)
    pts = lobe_points(rng, P)
    mg, b, peak, narrow = check_directional_bound(rng, pts, widen)
    # the bound follows the lobe: at the peak within a small factor for both distributions
    for dist in (B, AS):
        rows = np.repeat(peak & narrow & pts.ggx_lobe & (pts.ggx[:, microfacet.DIST_COLUMN] == dist)
                         & (pts.diffuse.max(1) == 0), K)
        rows &= mg.max(1) > 1e-20
        ratio = b[rows].max(1) / mg[rows].max(1)
        assert rows.sum() > 50 and np.median(ratio) < 20, (dist, np.median(ratio))


@pytest.mark.parametrize("kind", ["omni", "directional"])
def test_block_bound_is_conservative_with_mixed_distributions(kind):
    """Blocks of 4 points whose lobes mix GGX, Beckmann and Ashikhmin-Shirley
    (blockcuts: the max of the distributions' D bounds)."""
    rng = np.random.default_rng(930 if kind == "omni" else 931)
    b, m = 3000, 4
    pts = lobe_points(rng, b * m, dists=(microfacet.DIST_GGX, B, AS))
    centre, position, n, wo = block_geometry(rng, b, m)
    pts = ShadingPoints(position, n, n, wo, pts.diffuse, pts.specular, np.zeros(b * m), ggx=pts.ggx)
    keep = check_block_bound(rng, kind, pts, centre, m)[2]
    mixed = np.array([len(set(pts.ggx[i * m:(i + 1) * m, microfacet.DIST_COLUMN])) > 1 for i in keep])
    assert mixed.mean() > 0.5


@pytest.mark.parametrize("dist", [B, AS])
@pytest.mark.parametrize("rough", [0.3, 0.6])
@pytest.mark.parametrize("mu", [0.3, 0.9])
def test_sampled_reflections_integrate_the_lobe(dist, rough, mu):
    """The glossy bounce's estimator of a Beckmann / Ashikhmin-Shirley lobe
    (sample_lobe, lobe_reflection_weight): the mean weight f cos / pdf of
    sampled reflections equals the lobe's integral of M by quadrature, and
    the sampled directions' weight by bands of cos(theta_i) follows M's."""
    name = {B: "BECKMANN", AS: "ASHIKHMIN_SHIRLEY"}[dist]
    prog = sn.Program([sn.Op("bsdf_glossy", 0, [[0.9, 0.6, 0.3], [rough], None],
                             {"multiscatter": False, "distribution": name})], 1, 0)
    terms, wo, wi, mg, want = lobe_quadrature(prog, mu)
    assert microfacet.lobe_distribution(terms.ggx)[0] == dist
    r = 400000
    codes = np.full(r, dist)
    g, wo_r, h, c, wi_s, f = sampled_reflections(
        terms, wo, r, np.random.default_rng(5),
        lambda wo_r, g, u1, u2: microfacet.sample_lobe(wo_r, np.full(len(u1), g[0]), codes, u1, u2))
    w = microfacet.lobe_reflection_weight(np.full(r, g[0]), codes, np.full(r, mu), wi_s[:, 2], c, h[:, 2], f)
    check_sampled_against_quadrature(w, wi_s, wi, mg, want, rtol=0.015)
    # Cycles' pdf of the direction (Filter Glossy's): integrates to <= 1 over the hemisphere
    hq = wi.astype(np.float64) + wo.astype(np.float64)
    hq /= np.linalg.norm(hq, axis=1, keepdims=True)
    pdf = microfacet.lobe_reflection_pdf(np.full(len(wi), g[0]), np.full(len(wi), dist), np.full(len(wi), mu),
                                         hq[:, 2], (hq * wi).sum(1))
    total = pdf.sum() * (2 * math.pi / len(wi))
    assert 0.5 < total <= 1.02


def _lobe_room(dist_name, rough=0.35):
    """The mixed-lights room with Glossy and Metallic BSDFs of a distribution."""
    scene = testscenes.room_with_mixed_lights(n_omni=60, n_oriented=60, n_sun=8, n_sky=64, width=40, height=30)
    progs = []
    for i in range(scene.mat_diffuse.shape[0]):
        base = [float(x) for x in scene.mat_diffuse[i]]
        params = {"multiscatter": False, "distribution": dist_name}
        if i % 2 == 0:
            ops = [sn.Op("bsdf_glossy", 0, [base, [rough], None], params)]
        else:
            ops = [sn.Op("bsdf_glossy", 0, [base, [0.6], None, [0.9, 0.9, 0.9]], {**params, "schlick": True})]
        progs.append(sn.Program(ops, 1, 0).to_json())
    scene.mat_program = tuple(progs)
    scene.validate()
    return scene


@pytest.mark.parametrize("dist_name", ["BECKMANN", "ASHIKHMIN_SHIRLEY"])
@pytest.mark.parametrize("block", [False, True])
def test_error_zero_equals_reference(dist_name, block):
    scene = _lobe_room(dist_name)
    renderer = Renderer(scene)
    try:
        ref = renderer.render(RenderSettings(reference=True, processes=False))
        exact = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, block_cuts=block,
                                               visibility_grid=False, processes=False))
        cut = renderer.render(RenderSettings(error=0.02, block_cuts=block, visibility_grid=False,
                                             processes=False))
    finally:
        renderer.close()
    scale = ref.radiance.max()
    assert scale > 0
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=1e-5, atol=1e-6 * scale)
    assert exact.stats.shadow_rays <= ref.stats.shadow_rays
    assert_within_cut_bound(cut, ref, f"{dist_name} block={block}")
