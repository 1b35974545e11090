"""eval_mg and the material term against hand-computed values."""

import math

import numpy as np
import pytest

from lightcuts_core.shading import (LUMINANCE, ShadingPoints, eval_mg, luminance,
                                    material_term, orthonormal_basis, powf, spot_factor)

RHO = 0.8


def plane_points(positions, normal=(0, 0, 1), wo=(0, 0, 1), diffuse=RHO, specular=0.0,
                 exponent=1.0):
    """Points on a plane, all with the same material."""
    positions = np.asarray(positions, np.float32).reshape(-1, 3)
    p = positions.shape[0]

    def rows(v):
        return np.tile(np.asarray(v, np.float32).reshape(1, -1), (p, 1))

    n = rows(normal)
    return ShadingPoints(positions, n, n.copy(), rows(wo), rows([diffuse] * 3),
                         rows([specular] * 3), np.full(p, exponent, np.float32))


def omni_lights(position, axis=(0, 0, -1), cos_half=-2.0, blend=0.0):
    return dict(omni_position=np.asarray([position], np.float32),
                omni_intensity=np.ones((1, 3), np.float32),
                omni_spot_axis=np.asarray([axis], np.float32),
                omni_spot_cos_half=np.asarray([cos_half], np.float32),
                omni_spot_blend=np.asarray([blend], np.float32))


def test_luminance():
    assert LUMINANCE.dtype == np.float32
    np.testing.assert_allclose(LUMINANCE, [0.2126, 0.7152, 0.0722])
    assert luminance(np.ones(3, np.float32)) == pytest.approx(1.0)
    out = luminance(np.zeros((4, 5, 3), np.float32))
    assert out.shape == (4, 5) and out.dtype == np.float32
    assert luminance(np.array([[0, 1, 0]], np.float64))[0] == pytest.approx(0.7152)


def test_point_light_above_lambert_plane():
    # d = 2 straight above: M G = rho/pi * cos 0 * 1/d^2 = rho / (4 pi)
    pts = plane_points([[0, 0, 0]])
    mg, wi, dist = eval_mg("omni", pts, np.array([0]), omni_lights([0, 0, 2]), np.array([0]))
    assert mg.dtype == np.float32 and mg.shape == (1, 3)
    np.testing.assert_allclose(mg, RHO / math.pi / 4, rtol=1e-6)
    np.testing.assert_allclose(wi, [[0, 0, 1]], atol=1e-7)
    np.testing.assert_allclose(dist, [2.0])


def test_point_light_below_the_surface_gives_zero():
    pts = plane_points([[0, 0, 0]])
    mg, _, _ = eval_mg("omni", pts, np.array([0]), omni_lights([0.3, 0, -2]), np.array([0]))
    assert np.all(mg == 0)


def test_oriented_light_at_45_degrees():
    # light at distance 2, 45 degrees off the receiver normal, its normal
    # pointing straight down: receiver cos = emitter cos = 1/sqrt 2
    s = math.sqrt(2.0)
    lights = dict(oriented_position=np.array([[s, 0, s]], np.float32),
                  oriented_normal=np.array([[0, 0, -1]], np.float32))
    pts = plane_points([[0, 0, 0]])
    mg, wi, dist = eval_mg("oriented", pts, np.array([0]), lights, np.array([0]))
    np.testing.assert_allclose(mg, RHO / math.pi * 0.5 / 4, rtol=1e-6)
    np.testing.assert_allclose(dist, [2.0], rtol=1e-6)
    # emitter tilted by 45 degrees towards the point: emitter cos = 1
    lights["oriented_normal"] = np.array([[-1 / s, 0, -1 / s]], np.float32)
    mg, _, _ = eval_mg("oriented", pts, np.array([0]), lights, np.array([0]))
    np.testing.assert_allclose(mg, RHO / math.pi / s / 4, rtol=1e-6)
    # emitter facing away: 0
    lights["oriented_normal"] = np.array([[0, 0, 1]], np.float32)
    mg, _, _ = eval_mg("oriented", pts, np.array([0]), lights, np.array([0]))
    assert np.all(mg == 0)


@pytest.mark.parametrize("blend", [0.0, 0.4])
def test_spot_inside_outside_and_blend_region(blend):
    half = math.radians(30)
    cos_half = math.cos(half)
    # points on the plane z = 0 seen from the spot at height 2 under angle theta
    thetas = np.radians([0.0, 10.0, 25.0, 28.0, 29.5, 35.0, 60.0])
    pos = np.stack([2 * np.tan(thetas), np.zeros_like(thetas), np.zeros_like(thetas)], 1)
    pts = plane_points(pos)
    lights = omni_lights([0, 0, 2], axis=(0, 0, -1), cos_half=cos_half, blend=blend)
    r = len(thetas)
    mg, _, _ = eval_mg("omni", pts, np.arange(r), lights, np.zeros(r, int))
    cos_t = np.cos(thetas)
    if blend == 0:
        spot = (cos_t > cos_half).astype(float)
    else:
        u = np.clip((cos_t - cos_half) / ((1 - cos_half) * blend), 0, 1)
        spot = u * u * (3 - 2 * u)
        assert 0 < spot[3] < 1 and 0 < spot[4] < spot[3]   # in the blend region
    d2 = (2 / cos_t) ** 2
    expected = RHO / math.pi * cos_t * spot / d2
    np.testing.assert_allclose(mg[:, 0], expected, rtol=2e-5, atol=1e-12)
    assert mg[0, 0] > 0 and np.all(mg[5:] == 0)


def test_spot_factor_values():
    cos_half = np.float32(0.5)
    c = np.array([1.0, 0.75, 0.5, 0.4], np.float32)
    # blend 1: smoothstep((c - .5) / .5)
    s = spot_factor(c, np.full(4, cos_half), np.ones(4, np.float32))
    u = np.clip((c - 0.5) / 0.5, 0, 1)
    np.testing.assert_allclose(s, u * u * (3 - 2 * u), atol=1e-6)
    # a plain omni light (cos_half < -1) is 1 everywhere
    s = spot_factor(c, np.full(4, -2, np.float32), np.zeros(4, np.float32))
    np.testing.assert_array_equal(s, 1)


def test_directional_at_normal_incidence():
    pts = plane_points([[5, -3, 1]])
    lights = dict(directional_direction=np.array([[0, 0, 1], [1, 0, 0]], np.float32))
    mg, wi, dist = eval_mg("directional", pts, np.array([0, 0]), lights, np.array([0, 1]))
    np.testing.assert_allclose(mg[0], RHO / math.pi, rtol=1e-6)
    np.testing.assert_allclose(mg[1], 0, atol=1e-7)      # grazing
    np.testing.assert_allclose(wi, lights["directional_direction"])
    assert np.all(np.isinf(dist))


@pytest.mark.parametrize("n", [1.0, 20.0, 1000.0])
def test_glossy_peak_in_the_mirror_direction(n):
    rho_s = 0.5
    # wo along the normal: mirror r = normal; light along r
    pts = plane_points([[0, 0, 0]], diffuse=0.0, specular=rho_s, exponent=n)
    lights = dict(directional_direction=np.array([[0, 0, 1]], np.float32))
    mg, _, _ = eval_mg("directional", pts, np.array([0]), lights, np.array([0]))
    np.testing.assert_allclose(mg[0], rho_s * (n + 2) / (2 * math.pi), rtol=1e-5)
    # wo at 60 degrees: the peak is at the mirror direction, times cos 60
    t = math.radians(60)
    wo = (math.sin(t), 0, math.cos(t))
    r = (-math.sin(t), 0, math.cos(t))
    pts = plane_points([[0, 0, 0]], wo=wo, diffuse=0.2, specular=rho_s, exponent=n)
    lights = dict(directional_direction=np.array([r, wo], np.float32))
    mg, _, _ = eval_mg("directional", pts, np.array([0, 0]), lights, np.array([0, 1]))
    peak = (0.2 / math.pi + rho_s * (n + 2) / (2 * math.pi)) * math.cos(t)
    np.testing.assert_allclose(mg[0], peak, rtol=1e-5)
    # towards wo the lobe cosine is cos 120 < 0: diffuse only
    np.testing.assert_allclose(mg[1], 0.2 / math.pi * math.cos(t), rtol=1e-5)


def test_glossy_off_peak_is_cos_power():
    n, rho_s, a = 50.0, 0.7, math.radians(5)
    pts = plane_points([[0, 0, 0]], diffuse=0.0, specular=rho_s, exponent=n)
    d = (math.sin(a), 0, math.cos(a))
    lights = dict(directional_direction=np.array([d], np.float32))
    mg, _, _ = eval_mg("directional", pts, np.array([0]), lights, np.array([0]))
    expected = rho_s * (n + 2) / (2 * math.pi) * math.cos(a) ** n * math.cos(a)
    np.testing.assert_allclose(mg[0], expected, rtol=1e-5)


def test_take_and_none_index_agree():
    rng = np.random.default_rng(3)
    p = 50
    n = rng.normal(size=(p, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    pts = ShadingPoints(rng.normal(size=(p, 3)), n, n, n, rng.random((p, 3)),
                        rng.random((p, 3)), rng.uniform(1, 100, p))
    lights = dict(omni_position=rng.normal(size=(7, 3)).astype(np.float32) * 3,
                  omni_spot_axis=np.tile(np.float32([0, 0, 1]), (7, 1)),
                  omni_spot_cos_half=np.full(7, -2, np.float32),
                  omni_spot_blend=np.zeros(7, np.float32))
    idx = rng.integers(0, p, 200)
    li = rng.integers(0, 7, 200)
    a = eval_mg("omni", pts, idx, lights, li)
    b = eval_mg("omni", pts.take(idx), None, lights, li)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert len(pts.take(idx)) == 200
    # eval does not modify the points
    diffuse = pts.diffuse.copy()
    eval_mg("omni", pts, None, lights, np.zeros(p, int))
    np.testing.assert_array_equal(pts.diffuse, diffuse)


def test_material_term_matches_formula():
    rng = np.random.default_rng(4)
    p = 1000
    n = rng.normal(size=(p, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    wo = rng.normal(size=(p, 3))
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    wi = rng.normal(size=(p, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    kd, ks, e = rng.random((p, 3)), rng.random((p, 3)), rng.uniform(0, 1000, p)
    ks[::3] = 0
    pts = ShadingPoints(np.zeros((p, 3)), n, n, wo, kd, ks, e)
    m = material_term(pts, None, wi.astype(np.float32))
    r = 2 * np.sum(n * wo, 1, keepdims=True) * n - wo
    lobe = np.maximum(np.sum(r * wi, 1), 0) ** e * (e + 2) / (2 * np.pi)
    expected = (kd / np.pi + ks * lobe[:, None]) * np.maximum(np.sum(n * wi, 1), 0)[:, None]
    np.testing.assert_allclose(m, expected, rtol=2e-3, atol=1e-6)


def test_powf_and_onb():
    c = np.array([0, 0, 0.5, 1, 0.9], np.float32)
    e = np.array([0, 3, 2, 1000, 10], np.float32)
    np.testing.assert_allclose(powf(c, e), [1, 0, 0.25, 1, 0.9 ** 10], rtol=1e-5)
    rng = np.random.default_rng(5)
    z = rng.normal(size=(10000, 3))
    z[:5] = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 0, -1 + 1e-7], [0, 1e-20, -1]]
    z = (z / np.linalg.norm(z, axis=1, keepdims=True)).astype(np.float32)
    t, b = orthonormal_basis(z)
    frame = np.stack([t, b, z], 1).astype(np.float64)
    np.testing.assert_allclose(frame @ frame.transpose(0, 2, 1),
                               np.broadcast_to(np.eye(3), frame.shape), atol=1e-6)
    np.testing.assert_allclose(np.linalg.det(frame), 1, atol=1e-5)


def _bump_reference(ns, n, wi):
    """Cycles' bump shadowing term written out (Conty Estevez et al. 2019):
    valid = (ns.wi)(ns.n) >= 0; g = valid / (1 + (sqrt(1 + alpha^2 tan^2(ns, wi)) - 1) / 2),
    alpha^2 = clamp(tan^2(ns, n) / 8, 0, 1), in float64."""
    ns, n, wi = (np.asarray(a, np.float64) for a in (ns, n, wi))
    cos_sn = np.sum(ns * n, axis=1)
    cos_si = np.sum(ns * wi, axis=1)
    a2 = np.clip(0.125 * (1 / cos_sn ** 2 - 1), 0, 1)
    tan2 = 1 / cos_si ** 2 - 1
    valid = (cos_si * cos_sn >= 0).astype(float)
    return valid / (1 + (np.sqrt(1 + a2 * tan2) - 1) / 2), valid


def _bumped_points(p, rng, mapped_fraction):
    """p points on z = 0 with the geometric/shading normal +z, a fraction
    of them normal-mapped (smooth normal tilted up to 40 degrees; a few
    flipped below the surface)."""
    pos = np.c_[rng.uniform(-1, 1, (p, 2)), np.zeros(p)].astype(np.float32)
    n = np.tile(np.float32([0, 0, 1]), (p, 1))
    tilt = np.radians(rng.uniform(0, 40, p))
    phi = rng.uniform(0, 2 * np.pi, p)
    ns = np.c_[np.sin(tilt) * np.cos(phi), np.sin(tilt) * np.sin(phi), np.cos(tilt)]
    ns[: p // 10] *= -1
    ns = np.where((rng.uniform(size=p) < mapped_fraction)[:, None], ns, n).astype(np.float32)
    pts = ShadingPoints(pos, n, n.copy(), n.copy(), np.full((p, 3), RHO, np.float32),
                        np.zeros((p, 3), np.float32), np.ones(p, np.float32), smooth_normal=ns)
    return pts, ns, n


def test_bump_shadowing_matches_the_written_out_term():
    from lightcuts_core.shading import bump_shadowing, bump_table
    rng = np.random.default_rng(3)
    pts, ns, n = _bumped_points(2000, rng, 1.0)
    wi = rng.normal(size=(2000, 3))
    wi[:, 2] = np.abs(wi[:, 2])
    wi = (wi / np.linalg.norm(wi, axis=1, keepdims=True)).astype(np.float32)
    g, valid = bump_shadowing(bump_table(pts), wi[:, 0].copy(), wi[:, 1].copy(), wi[:, 2].copy())
    g_ref, valid_ref = _bump_reference(ns, n, wi)
    ok = np.abs(np.sum(ns * wi, axis=1)) > 1e-3  # (away from grazing light)
    assert (valid[ok] == valid_ref[ok]).all()
    np.testing.assert_allclose(g[ok], g_ref[ok], rtol=1e-5, atol=1e-6)
    assert ((g >= 0) & (g <= 1)).all() and valid.min() == 0 and g.min() < 0.9


@pytest.mark.parametrize("mapped_fraction", [0.0, 0.3, 1.0])
def test_eval_mg_bump_term_only_where_mapped(mapped_fraction):
    """eval_mg over a batch with some points normal-mapped: each pair's M*G
    equals M*G of its point alone (the selection of mapped pairs is exact),
    and M*G of an unmapped point is the plain diffuse term."""
    rng = np.random.default_rng(5)
    pts, ns, n = _bumped_points(400, rng, mapped_fraction)
    lights = omni_lights((0.3, -0.2, 1.5))
    lights["omni_position"] = rng.uniform(-2, 2, (50, 3)).astype(np.float32)
    lights["omni_position"][:, 2] = np.abs(lights["omni_position"][:, 2]) + 0.1
    for k in ("omni_intensity", "omni_spot_axis", "omni_spot_cos_half", "omni_spot_blend"):
        lights[k] = np.repeat(lights[k], 50, axis=0)
    point_idx = rng.integers(0, 400, 5000)
    light_idx = rng.integers(0, 50, 5000)
    mg = eval_mg("omni", pts, point_idx, lights, light_idx)[0]
    for i in np.unique(point_idx)[:40]:
        one = ShadingPoints(*(a[i:i + 1] for a in (pts.position, pts.normal, pts.geo_normal, pts.wo, pts.diffuse,
                                                     pts.specular, pts.exponent)), smooth_normal=ns[i:i + 1])
        k = np.flatnonzero(point_idx == i)
        mg_one = eval_mg("omni", one, np.zeros(k.size, np.intp), lights, light_idx[k])[0]
        np.testing.assert_array_equal(mg[k], mg_one)
    plain = ~pts.mapped[point_idx]
    d = lights["omni_position"][light_idx] - pts.position[point_idx]
    r = np.linalg.norm(d, axis=1)
    expect = RHO / np.pi * np.maximum(d[:, 2] / r, 0) / r ** 2
    np.testing.assert_allclose(mg[plain, 0], expect[plain], rtol=1e-5, atol=1e-7)
    if mapped_fraction:
        wi = d / r[:, None]
        g_ref, _ = _bump_reference(ns[point_idx], n[point_idx], wi)
        m = ~plain & (np.abs(np.sum(ns[point_idx] * wi, axis=1)) > 1e-3)
        np.testing.assert_allclose(mg[m, 0], (expect * g_ref)[m], rtol=2e-5, atol=1e-7)
