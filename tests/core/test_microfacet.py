"""The GGX lobe (lightcuts_core/microfacet.py, shading.ggx_mg) and its bounds.

- ggx_mg equals an independent float64 evaluation of the microfacet BRDF
  (Walter et al. 2007, height-correlated Smith G2) of Cycles' convention;
- the multiscatter weight makes a white lobe conserve energy (a furnace);
- the bounds (bounds.upper_bound_mg / error_bound and the block bounds) are
  >= the exact M*G of every light of a node, over many random GGX points
  (dielectric, metal and constant Fresnel, roughness 0.05..1, grazing
  views), boxes and directions, widened sky lobes included;
- Lightcuts at error 0 equals the exact reference on a room of GGX
  materials (per-pixel and block cuts).
"""

import math

import numpy as np
import pytest

from lightcuts_core import microfacet, node_programs as sn, testscenes
from lightcuts_core.bounds import NodeTable, error_bound, upper_bound_mg
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.shading import LUMINANCE, ShadingPoints, eval_mg, ggx_mg, ggx_table
from cut_bounds import assert_within_cut_bound
from test_bounds import K, directions_in_cones, lights_in_boxes, random_boxes, random_cones, unit

P = 12000


def random_views(rng, p):
    """(n (p,3), wo (p,3)) random unit normals and views on their side:
    the first p // 20 head-on, the next p // 20 grazing (cos 1e-3 .. 0.05)."""
    n = unit(rng, p)
    wo = unit(rng, p)
    wo *= np.where(np.sum(wo * n, 1) < 0, -1, 1)[:, None]
    k = p // 20
    wo[:k] = n[:k]                                     # head-on
    t = np.cross(n[k:2 * k], unit(rng, k))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    wo[k:2 * k] = t + n[k:2 * k] * rng.uniform(1e-3, 0.05, (k, 1))   # grazing
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    return n, wo


def ggx_points(rng, p, far=False):
    """Random shading points, 3/4 of them with a GGX lobe."""
    n, wo = random_views(rng, p)
    kind = rng.integers(0, 4, p)                       # 0 diffuse only, 1 dielectric, 2 metal, 3 constant
    diffuse = rng.random((p, 3)) * (rng.random(p) < 0.7)[:, None]
    rough = rng.uniform(0.1, 1.0, p)
    rough[rng.random(p) < 0.1] = 0.05      # below surface.MIRROR_ROUGHNESS: a mirror in a render, the bound still holds
    ggx = np.zeros((p, 14), np.float32)
    ggx[:, 0] = np.where(kind > 0, rough ** 4, 0)
    ggx[:, 1] = rng.uniform(1.1, 2.6, p)
    w = rng.uniform(0.2, 1.5, (p, 3))
    f0 = rng.random((p, 3))
    ggx[kind == 1, 8:11] = w[kind == 1]
    ggx[kind == 2, 2:5] = (w * f0)[kind == 2]
    ggx[kind == 2, 5:8] = (w * (1 - f0))[kind == 2]
    ggx[kind == 3, 2:5] = w[kind == 3]
    # half the metals with an F82 tint below white (E > 0)
    tinted = (kind == 2) & (rng.random(p) < 0.5)
    ggx[tinted, 11:14] = (w * microfacet.f82_tint_b(f0, rng.random((p, 3))))[tinted]
    specular = (np.maximum(ggx[:, 2:5], 0) + ggx[:, 5:8] + ggx[:, 8:11]).astype(np.float32)
    position = rng.normal(size=(p, 3)) * 3
    if far:
        position += rng.choice([-1000, 1000], size=(p, 3)) * rng.random((p, 1))
    return ShadingPoints(position, n, n, wo, diffuse, specular, np.zeros(p), ggx=ggx)


def cycles_ggx(n, wo, wi, a2, eta, a, b, c, e):
    """Independent float64 M (R,3): F D G2 / (4 n.wo), 0 unless n.wi, n.wo > 0."""
    n, wo, wi = (np.asarray(x, np.float64) for x in (n, wo, wi))
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    cos_h = np.sum(n * h, 1)
    d = a2 / (math.pi * (1 + (a2 - 1) * cos_h ** 2) ** 2)
    co, ci = np.sum(n * wo, 1), np.sum(n * wi, 1)

    def lam(cos):
        return 0.5 * (np.sqrt(1 + a2 * (1 / np.maximum(cos, 1e-300) ** 2 - 1)) - 1)

    g2 = 1 / (1 + lam(co) + lam(ci))
    cvh = np.clip(np.sum(wi * h, 1), 0, 1)
    f = a + b * ((1 - cvh) ** 5)[:, None] + c * microfacet.fresnel_dielectric(cvh, eta)[:, None]
    f = np.maximum(f - e * (cvh * (1 - cvh) ** 6)[:, None], 0)
    m = f * (d * g2 / (4 * co))[:, None]
    return np.where(((ci > 0) & (co > 1e-4))[:, None], m, 0)


def test_ggx_matches_the_microfacet_brdf():
    rng = np.random.default_rng(7)
    pts = ggx_points(rng, 20000)
    wi = unit(rng, 20000).astype(np.float32)
    # half of them near the peak (the mirror direction)
    near = rng.random(20000) < 0.5
    r = pts.mirror + 0.05 * rng.normal(size=(20000, 3))
    wi[near] = (r / np.linalg.norm(r, axis=1, keepdims=True))[near]
    # (roughness >= 0.1; the sharper lobes a render shades, from
    # surface.MIRROR_ROUGHNESS up: test_sharp_ggx_matches_the_microfacet_brdf)
    g = pts.ggx_lobe & (pts.ggx[:, 0] >= np.float32(0.1) ** 4)
    t = ggx_table(pts)[g]
    ci = np.maximum(np.sum(pts.normal[g] * wi[g], 1), 0).astype(np.float32)
    got = ggx_mg(t, pts.normal[g], pts.wo[g], wi[g, 0].copy(), wi[g, 1].copy(), wi[g, 2].copy(), ci)
    gg = pts.ggx[g].astype(np.float64)
    want = cycles_ggx(pts.normal[g], pts.wo[g], wi[g], gg[:, 0], gg[:, 1], gg[:, 2:5], gg[:, 5:8], gg[:, 8:11], gg[:, 11:14])
    scale = np.maximum(want, 1e-3 * want.max())
    assert np.max(np.abs(got - want) / scale) < 2e-3
    assert (want > 0).mean() > 0.3
    # eval_mg of directional lights (material_term) agrees with ggx_mg plus the diffuse lobe
    mg, _, _ = eval_mg("directional", pts, None, {"directional_direction": wi}, np.arange(20000))
    diff = pts.diffuse / np.pi * np.maximum(np.sum(pts.normal * wi, 1), 0)[:, None]
    np.testing.assert_allclose(mg[g], diff[g] + got, rtol=1e-5, atol=1e-7)
    assert g.sum() > 0.6 * len(pts)


def test_sharp_ggx_matches_the_microfacet_brdf():
    """The sharpest lobes a render shades as GGX (roughness from
    surface.MIRROR_ROUGHNESS to 0.1; smoother ones are mirrors): ggx_mg
    within 1e-2 of the float64 BRDF (float32 near so sharp a peak)."""
    from lightcuts_core import surface
    rng = np.random.default_rng(11)
    pts = ggx_points(rng, 20000)
    rough = rng.uniform(surface.MIRROR_ROUGHNESS, 0.1, 20000)
    pts.ggx[:, 0] = np.where(pts.ggx[:, 0] > 0, rough ** 4, 0).astype(np.float32)
    wi = unit(rng, 20000).astype(np.float32)
    near = rng.random(20000) < 0.5
    r = pts.mirror + 0.02 * rng.normal(size=(20000, 3))
    wi[near] = (r / np.linalg.norm(r, axis=1, keepdims=True))[near]
    g = pts.ggx_lobe & (pts.ggx[:, 0] > 0)
    t = ggx_table(pts)[g]
    ci = np.maximum(np.sum(pts.normal[g] * wi[g], 1), 0).astype(np.float32)
    got = ggx_mg(t, pts.normal[g], pts.wo[g], wi[g, 0].copy(), wi[g, 1].copy(), wi[g, 2].copy(), ci)
    gg = pts.ggx[g].astype(np.float64)
    want = cycles_ggx(pts.normal[g], pts.wo[g], wi[g], gg[:, 0], gg[:, 1], gg[:, 2:5], gg[:, 5:8], gg[:, 8:11],
                      gg[:, 11:14])
    scale = np.maximum(want, 1e-3 * want.max())
    assert np.max(np.abs(got - want) / scale) < 1e-2
    assert (want > 0).mean() > 0.3


@pytest.mark.parametrize("rough", [0.2, 0.5, 1.0])
@pytest.mark.parametrize("mu", [0.2, 0.6, 1.0])
def test_white_multiscatter_lobe_conserves_energy(rough, mu):
    """A white Glossy BSDF (Fss = 1: W = 1 / E) reflects all the light it
    receives under a uniform sky: int M dw_i = E W = 1 (to the tables'
    interpolation)."""
    prog = sn.Program([sn.Op("bsdf_glossy", 0, [[1.0, 1.0, 1.0], [rough], None])], 1, 0)
    z = np.array([[0.0, 0.0, 1.0]], np.float32)
    wo = np.array([[math.sqrt(1 - mu * mu), 0.0, mu]], np.float32)
    terms = sn.evaluate(prog, sn.Context(1, z, z, z, wo, None, lambda name: None))
    pts = ShadingPoints(np.zeros((1, 3)), z, z, wo, np.zeros((1, 3)), terms.specular, np.zeros(1), ggx=terms.ggx)
    # quadrature over the hemisphere: cos-theta stratified, fine near the peak
    nt, nphi = 1500, 720
    ct = (np.arange(nt) + 0.5) / nt
    phi = (np.arange(nphi) + 0.5) * 2 * math.pi / nphi
    ct, phi = np.meshgrid(ct, phi)
    st = np.sqrt(1 - ct ** 2)
    wi = np.stack([st * np.cos(phi), st * np.sin(phi), ct], -1).reshape(-1, 3).astype(np.float32)
    mg, _, _ = eval_mg("directional", pts, np.zeros(len(wi), int), {"directional_direction": wi},
                       np.arange(len(wi)))
    total = mg[:, 1].astype(np.float64).sum() * (2 * math.pi / (nt * nphi))
    assert total == pytest.approx(1.0, abs=0.02)


def test_albedo_tables():
    mu = np.linspace(0.05, 1, 8)
    np.testing.assert_allclose(microfacet.albedo_e(np.zeros(8), mu), 1, atol=2e-3)
    e = microfacet.albedo_e(np.linspace(0, 1, 8), np.ones(8))
    assert np.all(np.diff(e) <= 1e-6) and e[-1] < 0.5
    # the remap's mean for a smooth lobe is the remap at the view
    s = microfacet.remap_s(np.full(3, 1e-3), np.array([0.3, 0.6, 0.9]), np.full(3, 1.5))
    f = microfacet.fresnel_dielectric(np.array([0.3, 0.6, 0.9]), 1.5)
    np.testing.assert_allclose(s, (f - 0.04) / 0.96, atol=2e-3)


def _check(kind, pts, bound, lights, k, intensity=None, table=None, nodes=None, **kw):
    point_idx = np.repeat(np.arange(len(pts)), k)
    mg, _, _ = eval_mg(kind, pts, point_idx, lights, np.arange(len(pts) * k))
    b = np.repeat(bound, k, 0)
    assert np.all(np.isfinite(mg)) and np.all(mg >= 0)
    bad = mg > b
    if bad.any():
        i, c = np.argwhere(bad)[0]
        pytest.fail(f"{kind}: {int(bad.sum())} violations; e.g. pair {i} channel {c}: "
                    f"mg {mg[i, c]!r} > bound {b[i, c]!r}")
    if table is not None:
        err = error_bound(kind, pts, np.arange(len(pts)), table, nodes, **kw)
        lum = (mg * np.repeat(intensity, k, 0)) @ LUMINANCE
        assert np.all(lum <= np.repeat(err, k) * (1 + 1e-4) + 1e-30)
    glossy = np.repeat(pts.ggx_lobe, k)
    assert (mg[glossy].max(1) > 0).mean() > 0.1
    return mg, b


def check_omni_and_oriented_bounds(rng, pts):
    """The omni and oriented bounds of random boxes (random_boxes) around
    the points pts (P,) are finite and >= M*G of K lights sampled in each
    box (_check; oriented lights with normals in random cones)."""
    bmin, bmax = random_boxes(rng, pts)
    intensity = rng.random((P, 3)).astype(np.float32)
    bound = upper_bound_mg("omni", pts, np.arange(P), bmin, bmax)
    assert np.all(np.isfinite(bound)) and np.all(bound >= 0)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    lights = dict(omni_position=pos, omni_spot_axis=np.zeros((P * K, 3), np.float32),
                  omni_spot_cos_half=np.full(P * K, -2, np.float32), omni_spot_blend=np.zeros(P * K, np.float32))
    _check("omni", pts, bound, lights, K, intensity, NodeTable(bmin, bmax, intensity), np.arange(P))
    axis, half, cone_cos = random_cones(rng, P)
    bound = upper_bound_mg("oriented", pts, np.arange(P), bmin, bmax, axis, cone_cos)
    lights = dict(oriented_position=pos, oriented_normal=directions_in_cones(rng, axis, half, K))
    _check("oriented", pts, bound, lights, K, intensity, NodeTable(bmin, bmax, intensity, axis, cone_cos),
           np.arange(P))


@pytest.mark.parametrize("round_", range(2))
def test_ggx_omni_and_oriented_bounds_are_conservative(round_):
    rng = np.random.default_rng(500 + round_)
    check_omni_and_oriented_bounds(rng, ggx_points(rng, P, far=round_ == 1))


def check_directional_bound(rng, pts, widen):
    """The directional bound of random direction cones (narrow ones and
    ones about the mirror direction among them) for the points pts (P,),
    widened by widen, is >= M*G of K directions sampled in each (_check).
    Returns (mg, b) of _check and the cones' (P,) bool peak and narrow."""
    axis, half, _ = random_cones(rng, P)
    narrow = rng.random(P) < 0.5
    half[narrow] = rng.uniform(0, 0.05, int(narrow.sum()))
    # a quarter of the cones around the mirror direction (the peak)
    peak = rng.random(P) < 0.25
    axis[peak] = pts.mirror[peak]
    d = directions_in_cones(rng, axis, half, K)
    box = d.reshape(P, K, 3)
    bmin, bmax = box.min(1), box.max(1)
    intensity = rng.random((P, 3)).astype(np.float32)
    lights = dict(directional_direction=d)
    if widen > 0:
        # every light stands for a sky sample (the widened lobes, shading.widened_a2)
        lights["directional_solid_angle"] = np.full(P * K, 4 * math.pi / 4096, np.float32)
    bound = upper_bound_mg("directional", pts, np.arange(P), bmin, bmax, widen=widen)
    mg, b = _check("directional", pts, bound, lights, K, intensity, NodeTable(bmin, bmax, intensity),
                   np.arange(P), widen=widen)
    return mg, b, peak, narrow


@pytest.mark.parametrize("widen", [0.0, 8 * (4 * math.pi / 4096) / (2 * math.pi)])
def test_ggx_directional_bound_is_conservative(widen):
    rng = np.random.default_rng(600)
    check_directional_bound(rng, ggx_points(rng, P), widen)


def _ggx_room(rough=0.3):
    """The mixed-lights room with its materials as Principled BSDFs (a
    dielectric of roughness ``rough``, a metal, a Glossy BSDF), per point."""
    scene = testscenes.room_with_mixed_lights(n_omni=60, n_oriented=60, n_sun=8, n_sky=64, width=40, height=30)
    m = scene.mat_diffuse.shape[0]
    progs = []
    for i in range(m):
        base = [float(x) for x in scene.mat_diffuse[i]]
        if i % 3 == 0:
            ops = [sn.Op("principled", 0, [base, [0.0], [rough], [1.5], [1.0], None, [0.5], [1.0, 1.0, 1.0],
                                           [0.0], [0.0, 0.0, 0.0], [0.0]])]
        elif i % 3 == 1:
            ops = [sn.Op("principled", 0, [base, [1.0], [0.5], [1.5], [1.0], None, [0.5], [1.0, 1.0, 1.0],
                                           [0.0], [0.0, 0.0, 0.0], [0.0]])]
        else:
            ops = [sn.Op("bsdf_glossy", 0, [base, [0.25], None])]
        progs.append(sn.Program(ops, 1, 0).to_json())
    scene.mat_program = tuple(progs)
    scene.validate()
    return scene


@pytest.mark.parametrize("block", [False, True])
def test_error_zero_equals_reference_with_ggx(block):
    scene = _ggx_room()
    renderer = Renderer(scene)
    try:
        ref = renderer.render(RenderSettings(reference=True, processes=False))
        exact = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, block_cuts=block,
                                               visibility_grid=False, processes=False))
        cut = renderer.render(RenderSettings(error=0.02, block_cuts=block, visibility_grid=False,
                                             processes=False))
        small = renderer.render(RenderSettings(max_cut=12, block_cuts=block, visibility_grid=False,
                                               processes=False))
    finally:
        renderer.close()
    scale = ref.radiance.max()
    assert scale > 0
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=1e-5, atol=1e-6 * scale)
    assert exact.stats.shadow_rays <= ref.stats.shadow_rays
    # every pixel within its cut's error bound (the block bounds included)
    assert_within_cut_bound(cut, ref, f"ggx block={block}")
    assert_within_cut_bound(small, ref, f"ggx max_cut 12 block={block}")
    # at the default threshold the image stays close to the reference
    y, yr = cut.radiance @ LUMINANCE, ref.radiance @ LUMINANCE
    keep = yr > 0.01 * yr.mean()
    assert np.mean(np.abs(y - yr)[keep] / yr[keep]) < 0.02


# ---------------------------------------------------------------------------
# the Fresnel bound over a node (bounds.ggx_fresnel_bound)


def test_fresnel_bound_holds_on_its_interval():
    """F(c) <= ggx_fresnel_bound for every c in [c_lo, 1], c_lo =
    sqrt((1 - cos_back_ub) / 2), over random coefficients (negative A and E
    included) and eta in [0.1, 8] (outside the monotone range F_d <= 1)."""
    from lightcuts_core.bounds import ggx_fresnel_bound
    rng = np.random.default_rng(700)
    r = 4000
    t = np.zeros((r, 24), np.float32)
    t[:, 1] = np.where(rng.random(r) < 0.8, rng.uniform(1.0, 3.5, r), rng.uniform(0.1, 8.0, r))
    t[:, 2:5] = rng.uniform(-0.5, 1.0, (r, 3))
    t[:, 5:8] = rng.uniform(0, 1.0, (r, 3))
    t[:, 8:11] = rng.uniform(0, 1.5, (r, 3))
    t[:, 11:14] = rng.uniform(-0.5, 2.0, (r, 3))
    cos_back = rng.uniform(0, 1, r).astype(np.float32)
    cos_back[rng.random(r) < 0.2] = 0
    cos_back[rng.random(r) < 0.1] = 1
    bound = ggx_fresnel_bound(t, cos_back)
    c_lo = np.sqrt((1 - cos_back.astype(np.float64)) / 2)
    for u in np.linspace(0, 1, 201):
        c = (c_lo + u * (1 - c_lo)).astype(np.float32)
        f = microfacet.fresnel(c, t[:, 1], t[:, 2:5], t[:, 5:8], t[:, 8:11], t[:, 11:14])
        bad = f > bound
        assert not bad.any(), f"u {u}: {int(bad.sum())} violations, e.g. {f[bad][:3]} > {bound[bad][:3]}"


def _dielectric_points(rng, p, grazing=False):
    """Principled-like dielectric GGX points (no diffuse), eta 1.5."""
    pts = ggx_points(rng, p)
    g = pts.ggx.copy()
    g[:, 0] = rng.uniform(0.1, 1.0, p) ** 4
    g[:, 1] = 1.5
    g[:, 2:8] = 0
    g[:, 8:11] = rng.uniform(0.2, 1.5, (p, 3))
    g[:, 11:14] = 0
    n, wo = pts.normal.astype(np.float64), pts.wo.astype(np.float64)
    if grazing:
        # views within 0.5..3 degrees of the horizon
        t = np.cross(n, unit(rng, p))
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        wo = t + n * np.tan(np.radians(rng.uniform(0.5, 3.0, p)))[:, None]
        wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    return ShadingPoints(pts.position, n, n, wo, np.zeros((p, 3)), g[:, 8:11], np.zeros(p), ggx=g)


def _boxes_towards(rng, pts, dirs, dist, size):
    """Boxes of half extent ``size`` centred at x + dist dirs (P,3)."""
    c = pts.position + dist * dirs
    return (c - size).astype(np.float32), (c + size).astype(np.float32)


def test_fresnel_bound_is_tighter_away_from_grazing(monkeypatch):
    """Dielectric pairs whose lights all lie within ~70 degrees of the view:
    the bound with the node's Fresnel bound is conservative and below a
    tenth of the old one (F <= A+ + B+ + C+ = rho_s) on every pair."""
    from lightcuts_core import bounds
    rng = np.random.default_rng(710)
    p = 6000
    pts = _dielectric_points(rng, p)
    n, wo = pts.normal.astype(np.float64), pts.wo.astype(np.float64)
    # directions within 60 degrees of wo (above the horizon), box radius 1/4 of the distance
    d = wo + 0.8 * unit(rng, p)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where((np.sum(d * n, 1) > 0.05)[:, None], d, n)
    dist = rng.uniform(1, 5, p)[:, None]
    bmin, bmax = _boxes_towards(rng, pts, d, dist, 0.25 * dist / math.sqrt(3))
    intensity = rng.random((p, 3)).astype(np.float32)
    new = upper_bound_mg("omni", pts, None, bmin, bmax)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    lights = dict(omni_position=pos, omni_spot_axis=np.zeros((p * K, 3), np.float32),
                  omni_spot_cos_half=np.full(p * K, -2, np.float32), omni_spot_blend=np.zeros(p * K, np.float32))
    _check("omni", pts, new, lights, K, intensity, NodeTable(bmin, bmax, intensity), np.arange(p))
    monkeypatch.setattr(bounds, "ggx_fresnel_bound",
                        lambda t, cos_back, terms=None: np.maximum(t[:, 2:5], 0) + t[:, 5:8] + t[:, 8:11])
    old = upper_bound_mg("omni", pts, None, bmin, bmax)
    lit = old.max(1) > 0
    assert lit.mean() > 0.5
    assert np.all(new[lit] < 0.1 * old[lit])


def test_fresnel_bound_holds_near_grazing():
    """Grazing views and lights near the backward direction -wo (c -> 0,
    F -> 1): the bound stays >= the exact M*G; there it is close to the old one."""
    rng = np.random.default_rng(720)
    p = 6000
    pts = _dielectric_points(rng, p, grazing=True)
    n, wo = pts.normal.astype(np.float64), pts.wo.astype(np.float64)
    # lights a little above -wo (wi = -wo + n tan(0.5..10 deg)), small boxes
    d = -wo + n * np.tan(np.radians(rng.uniform(0.5, 10, p)))[:, None]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    dist = rng.uniform(1, 5, p)[:, None]
    bmin, bmax = _boxes_towards(rng, pts, d, dist, 0.02 * dist)
    intensity = rng.random((p, 3)).astype(np.float32)
    bound = upper_bound_mg("omni", pts, None, bmin, bmax)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    lights = dict(omni_position=pos, omni_spot_axis=np.zeros((p * K, 3), np.float32),
                  omni_spot_cos_half=np.full(p * K, -2, np.float32), omni_spot_blend=np.zeros(p * K, np.float32))
    mg, b = _check("omni", pts, bound, lights, K, intensity, NodeTable(bmin, bmax, intensity), np.arange(p))
    # the exact F there is large: the bound's Fresnel factor is most of C
    from lightcuts_core.bounds import ggx_fresnel_bound, _cos_ub_cols, _box, _frame_cols
    _, _, c2, s, m2 = _box(bmin, bmax, pts.position)
    cb = _cos_ub_cols(_frame_cols(pts.frame_back), c2, s, m2)
    f = ggx_fresnel_bound(ggx_table(pts), cb)
    assert np.median(f / pts.ggx[:, 8:11]) > 0.5


def block_geometry(rng, b, m):
    """b blocks of m points: (centre (b*m, 3) each block's centre repeated,
    position (b*m, 3) within 0.001-0.1 of it, unit normals n and views wo
    (b*m, 3) spread 0.2 about the block's, wo on n's side)."""
    centre = np.repeat(rng.normal(size=(b, 3)) * 3, m, 0)
    position = centre + rng.normal(size=(b * m, 3)) * np.repeat(rng.uniform(0.001, 0.1, (b, 1)), m, 0)
    n = np.repeat(unit(rng, b), m, 0) + 0.2 * unit(rng, b * m)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    wo = np.repeat(unit(rng, b), m, 0) + 0.2 * unit(rng, b * m)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    wo *= np.where(np.sum(wo * n, 1) < 0, -1, 1)[:, None]
    return centre, position, n, wo


def check_block_bound(rng, kind, pts, centre, m):
    """The block bound (blockcuts.group_upper_bound_mg, kind "omni" or
    "directional") of blocks of m consecutive points of pts (B*m,) about
    centre (B*m, 3) (each block's centre, repeated) >= the exact M*G of
    every point of the block and K lights of its node: random boxes away
    from the blocks, or direction cones up to 0.3 rad. Returns (bound, the
    groups' rows, keep: the blocks tested, bmin, bmax)."""
    from lightcuts_core import blockcuts
    b = len(pts) // m
    n, wo = pts.normal, pts.wo
    groups = blockcuts._Groups(pts, np.arange(b * m))
    start = np.arange(0, b * m, m)
    groups.add(start, start + m, np.ones(b, np.int32), np.arange(b))
    rows = groups.table
    one = ShadingPoints(centre[::m], n[::m], n[::m], wo[::m], np.zeros((b, 3)), np.zeros((b, 3)), np.zeros(b))
    if kind == "omni":
        bmin, bmax = random_boxes(rng, one)
        bmin, bmax = bmin - 0.2, bmax + 0.2
        far = np.all((bmin > centre[::m] + 0.5) | (bmax < centre[::m] - 0.5), axis=1)
        bmin, bmax = bmin[far], bmax[far]
        keep = np.flatnonzero(far)
    else:
        axis, _, _ = random_cones(rng, b)
        d = directions_in_cones(rng, axis, rng.uniform(0, 0.3, b), K).reshape(b, K, 3)
        bmin, bmax = d.min(1), d.max(1)
        keep = np.arange(b)
    bound = blockcuts.group_upper_bound_mg(kind, rows[keep], bmin, bmax)
    k = keep.size
    if kind == "omni":
        pos = lights_in_boxes(rng, bmin, bmax, K)
        lights = dict(omni_position=pos, omni_spot_axis=np.zeros((k * K, 3), np.float32),
                      omni_spot_cos_half=np.full(k * K, -2, np.float32), omni_spot_blend=np.zeros(k * K, np.float32))
    else:
        lights = dict(directional_direction=d[keep].reshape(-1, 3).astype(np.float32))
    # every point of each block with every light of its node
    point_idx = (keep[:, None, None] * m + np.arange(m)[None, :, None] + 0 * np.arange(K)[None, None, :]).ravel()
    light_idx = (np.arange(k)[:, None, None] * K + 0 * np.arange(m)[None, :, None] + np.arange(K)[None, None, :]).ravel()
    mg, _, _ = eval_mg(kind, pts, point_idx, lights, light_idx)
    bb = np.repeat(bound, m * K, 0)
    bad = mg > bb
    assert not bad.any(), f"{int(bad.sum())} violations, e.g. {mg[bad][:3]} > {bb[bad][:3]}"
    assert (mg.max(1) > 0).mean() > 0.1
    return bound, rows, keep, bmin, bmax


@pytest.mark.parametrize("kind", ["omni", "directional"])
def test_block_bound_is_conservative_and_tighter(kind, monkeypatch):
    """The block bound (blockcuts.group_upper_bound_mg) over blocks of 4
    GGX points (nearby positions, spread normals and views, shared or mixed
    eta) >= the exact M*G of every point of the block and every light of
    the node; on dielectric blocks it is below the bound with F <= rho_s."""
    from lightcuts_core import blockcuts
    rng = np.random.default_rng(730 if kind == "omni" else 731)
    b, m = 3000, 4
    pts = ggx_points(rng, b * m)
    g = pts.ggx.copy()
    same = np.repeat(rng.random(b) < 0.7, m)
    g[same, 1] = np.repeat(g[::m, 1], m)[same]
    centre, position, n, wo = block_geometry(rng, b, m)
    # a third of the blocks: dielectric GGX points without a diffuse lobe
    diffuse = pts.diffuse.copy()
    specular = pts.specular.copy()
    dq = np.arange(b * m) < (b // 3) * m
    g[dq, 0] = rng.uniform(0.1, 1.0, int(dq.sum())) ** 4
    g[dq, 2:8] = 0
    g[dq, 11:14] = 0
    g[dq, 8:11] = rng.uniform(0.2, 1.5, (int(dq.sum()), 3))
    specular[dq] = g[dq, 8:11]
    diffuse[dq] = 0
    pts = ShadingPoints(position, n, n, wo, diffuse, specular, np.zeros(b * m), ggx=g)
    bound, rows, keep, bmin, bmax = check_block_bound(rng, kind, pts, centre, m)
    # the old Fresnel factor (max K rho_s per channel) instead of the new one
    monkeypatch.setattr(blockcuts, "fresnel_interval", lambda cb: (cb * 0, cb * 0 + 1, cb * 0))
    monkeypatch.setattr(blockcuts, "fresnel_dielectric_ub", lambda c_lo, eta: c_lo * 0 + 1)
    old = blockcuts.group_upper_bound_mg(kind, rows[keep], bmin, bmax)
    diel = np.all((g[:, 2:8] == 0).reshape(b, m, 6).all(2) & (g[:, 0] > 0).reshape(b, m), axis=1)[keep]
    diel &= (pts.diffuse.reshape(b, m, 3).max((1, 2)) == 0)[keep] & (old.max(1) > 0)
    assert np.all(bound <= old * (1 + 1e-6))
    assert diel.sum() > 100
    assert np.median(bound[diel].max(1) / old[diel].max(1)) < 0.5


def lobe_quadrature(prog, mu, nt=1500, nphi=720):
    """A one-closure program's lobe seen from cos(theta_o) = mu (normal +z):
    its terms, wo (1, 3), and int M dw_i by midpoint quadrature over the
    hemisphere: (terms, wo, wi (nt nphi, 3), mg (nt nphi, 3), want (3,))."""
    z = np.array([[0.0, 0.0, 1.0]], np.float32)
    wo = np.array([[math.sqrt(1 - mu * mu), 0.0, mu]], np.float32)
    terms = sn.evaluate(prog, sn.Context(1, z, z, z, wo, None, lambda name: None))
    pts = ShadingPoints(np.zeros((1, 3)), z, z, wo, np.zeros((1, 3)), terms.specular, np.zeros(1), ggx=terms.ggx)
    ct = (np.arange(nt) + 0.5) / nt
    phi = (np.arange(nphi) + 0.5) * 2 * math.pi / nphi
    ct, phi = np.meshgrid(ct, phi)
    st = np.sqrt(1 - ct ** 2)
    wi = np.stack([st * np.cos(phi), st * np.sin(phi), ct], -1).reshape(-1, 3).astype(np.float32)
    mg, _, _ = eval_mg("directional", pts, np.zeros(len(wi), int), {"directional_direction": wi},
                       np.arange(len(wi)))
    want = mg.astype(np.float64).sum(0) * (2 * math.pi / (nt * nphi))
    return terms, wo, wi, mg, want


def sampled_reflections(terms, wo, r, rng, sample_h):
    """R reflections of the lobe about microfacet normals h = sample_h(wo_r,
    g, u1, u2): (g (15,), wo_r (r, 3), h, c = wo.h, wi_s (r, 3), F (r, 3))."""
    g = terms.ggx[0].astype(np.float64)
    wo_r = np.repeat(wo.astype(np.float64), r, axis=0)
    h = sample_h(wo_r, g, rng.random(r), rng.random(r))
    c = (wo_r * h).sum(1)
    wi_s = 2 * c[:, None] * h - wo_r
    f = microfacet.fresnel(np.clip(c, 0, 1).astype(np.float32), np.full(r, g[1], np.float32),
                           *(np.repeat(g[None, j:j + 3], r, 0).astype(np.float32) for j in (2, 5, 8, 11)))
    return g, wo_r, h, c, wi_s, f


def check_sampled_against_quadrature(w, wi_s, wi, mg, want, rtol):
    """The mean sampled weight f cos / pdf equals the quadrature's integral,
    and by bands of cos(theta_i) the sampled weight follows M's (the
    sampling density is right, not only its normalisation)."""
    r = len(w)
    np.testing.assert_allclose(w.mean(0), want, rtol=rtol)
    step = 2 * math.pi / len(wi)
    bands = np.linspace(0, 1, 6)
    cos_q = wi[:, 2].astype(np.float64)
    for lo, hi in zip(bands[:-1], bands[1:]):
        q = mg[(cos_q >= lo) & (cos_q < hi), 1].astype(np.float64).sum() * step
        s = w[(wi_s[:, 2] >= lo) & (wi_s[:, 2] < hi), 1].sum() / r
        assert s == pytest.approx(q, abs=rtol * want[1] + 1e-4), (lo, s, q)


@pytest.mark.parametrize("rough", [0.25, 0.5, 0.8])
@pytest.mark.parametrize("mu", [0.2, 0.5, 0.95])
def test_sampled_reflections_integrate_the_lobe(rough, mu):
    """The glossy bounce's estimator (sample_vndf, reflection_weight): the
    mean weight f cos / pdf of sampled reflections equals the lobe's
    integral int M dw_i by quadrature (a Principled dielectric layer, F
    varying with wi.h), and the sampled directions' histogram in cos(theta_i)
    follows M's (the density is the visible normals' one). (Sharper lobes
    at grazing views outrun the quadrature's grid.)"""
    prog = sn.Program([sn.Op("bsdf_glossy", 0, [[0.9, 0.6, 0.3], [rough], None])], 1, 0)
    terms, wo, wi, mg, want = lobe_quadrature(prog, mu)
    r = 400000
    g, wo_r, h, c, wi_s, f = sampled_reflections(
        terms, wo, r, np.random.default_rng(3),
        lambda wo_r, g, u1, u2: microfacet.sample_vndf(wo_r, np.full(len(u1), math.sqrt(g[0])), u1, u2))
    w = microfacet.reflection_weight(np.full(r, g[0]), np.full(r, mu), wi_s[:, 2], f)
    check_sampled_against_quadrature(w, wi_s, wi, mg, want, rtol=0.01)
