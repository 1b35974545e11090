"""Rough dielectric interfaces (lightcuts_core/dielectric.py): the sampled
refraction against the smooth interface and the glass albedo tables.

    .venv/bin/python -m pytest -q tests/core/test_dielectric.py
"""

import numpy as np
import pytest

from lightcuts_core import dielectric
from lightcuts_core.microfacet import fresnel_dielectric, reflection_weight, sample_vndf
from lightcuts_core.specular import fresnel_dielectric as specular_fresnel


def _view(theta):
    return np.array([[np.sin(theta), 0.0, np.cos(theta)]])


@pytest.mark.parametrize("eta", [1.5, 1 / 1.5])
def test_refract_about_the_normal_is_snell(eta):
    """h = n: wt is Snell's refraction (sin_t = sin_i / eta, in the plane of
    incidence, below the surface)."""
    for theta in (0.0, 0.3, 0.6):
        wo = _view(theta)
        wt, ok = dielectric.refract(wo, np.array([[0.0, 0.0, 1.0]]), np.array([eta]))
        sin_t = np.sin(theta) / eta
        assert ok[0]
        np.testing.assert_allclose(wt[0], [-sin_t, 0.0, -np.sqrt(1 - sin_t ** 2)], atol=1e-12)
    # total internal reflection leaving the glass at grazing incidence
    _, ok = dielectric.refract(_view(1.2), np.array([[0.0, 0.0, 1.0]]), np.array([1 / 1.5]))
    assert eta < 1 or True
    assert not ok[0]


def test_smooth_limit_weight_is_one_minus_fresnel():
    """A nearly smooth interface refracts with weight 1 - F(cos_i), the
    smooth dielectric's (specular.fresnel_dielectric)."""
    for theta in (0.1, 0.5, 1.0):
        wo = _view(theta)
        h = sample_vndf(wo, np.array([1e-4]), np.array([0.3]), np.array([0.7]))
        wt, ok = dielectric.refract(wo, h, np.array([1.5]))
        f = fresnel_dielectric((wo * h).sum(1), 1.5)
        w = dielectric.refraction_weight(np.array([1e-16]), wo[:, 2], wt[:, 2], f)
        smooth = 1 - specular_fresnel(np.array([np.cos(theta)]), np.array([1.5]))
        assert ok[0]
        np.testing.assert_allclose(w, smooth, rtol=1e-4)


@pytest.mark.parametrize("rough,eta", [(0.3, 1.5), (0.6, 1.45), (0.3, 1 / 1.5), (0.8, 1 / 1.33)])
def test_sampled_albedo_matches_the_quadrature(rough, eta):
    """The mean over VNDF-sampled microfacets of the reflection weight F
    G2/G1 plus the refraction weight (1-F) G2/G1 (what the renderer's rays
    carry) equals dielectric.glass_albedo within 1%, and the compensated
    white glass (W = 1 / E of the tables) keeps within 2% of all the energy."""
    rng = np.random.default_rng(1)
    k = 200_000
    a2 = np.full(k, rough ** 4)
    for mu in (0.9, 0.5, 0.2):
        wo = np.repeat(_view(np.arccos(mu)), k, axis=0)
        h = sample_vndf(wo, np.sqrt(a2), rng.random(k), rng.random(k))
        c = (wo * h).sum(1)
        f = np.clip(fresnel_dielectric(np.clip(c, 0, 1), eta), 0, 1)
        wi = 2 * c[:, None] * h - wo
        refl = reflection_weight(a2, wo[:, 2], wi[:, 2], f[:, None])[:, 0]
        wt, ok = dielectric.refract(wo, h, np.full(k, eta))
        refr = np.where(ok, dielectric.refraction_weight(a2, wo[:, 2], wt[:, 2], f), 0.0)
        sampled = (refl + refr).mean()
        quad = dielectric.glass_albedo(np.array([rough]), np.array([mu]), np.array([eta]))[0]
        assert abs(sampled - quad) <= 0.01 * quad, (mu, sampled, quad)
        w = dielectric.glass_weight(np.array([rough]), np.array([mu]), np.array([eta]), np.ones((1, 3)))[0, 0]
        assert abs(w * sampled - 1) <= 0.02, (mu, w, sampled)


def _principled_glass_terms(tint, rough, ior=1.45, base=(0.9, 0.6, 0.3)):
    """The Principled BSDF (Transmission 1, Specular Tint ``tint``) at three
    views of cosines MUS, through the front face."""
    from lightcuts_core import node_programs as sn
    ops = [sn.Op("principled", 0, [list(base), [0.0], [rough], [ior], [1.0], None, [0.5],
                                   list(tint), [1.0], [0.0, 0.0, 0.0], [0.0]])]
    k = len(MUS)
    n = np.tile(np.array([[0, 0, 1.0]], np.float32), (k, 1))
    inc = np.stack([np.sqrt(1 - MUS ** 2), np.zeros(k), MUS], 1).astype(np.float32)
    return sn.evaluate(sn.Program(ops, 1, 0), sn.Context(k, n, n, n, inc, None, lambda name: None))


MUS = np.array([0.95, 0.6, 0.25])


def _cycles_glass_fresnel(c, ior, tint):
    """(R (C,3), T (C,3)) of Cycles 5.0.1's Principled glass without its
    transmission tint (svm/closure.h: generalized Schlick of f0 =
    saturate(F0(ior) T), f90 = 1, exponent -ior; bsdf_microfacet.h
    microfacet_fresnel): s = saturate((F_d - F0) / (1 - F0)),
    R = mix(f0, 1, s), T = 1 - R, per channel."""
    f0 = ((ior - 1) / (ior + 1)) ** 2
    fd = specular_fresnel(np.asarray(c, np.float64), np.full(len(c), ior))
    s = np.clip((fd - f0) / (1 - f0), 0, 1)[:, None]
    f0t = np.clip(f0 * np.asarray(tint, np.float64), 0, 1)[None, :]
    r = f0t + (1 - f0t) * s
    return r, 1 - r


@pytest.mark.parametrize("rough", [0.0, 0.5])
def test_principled_glass_fresnel_takes_the_specular_tint(rough):
    """A Principled glass of Specular Tint T weights, per channel, its
    refraction by 1 - mix(F0 T, 1, s) (Cycles' generalized Schlick glass)
    instead of the untinted 1 - F_d: against the white-tint glass (same
    multiscatter weight, same sqrt(Base Color)), the refraction scales by
    T_cycles / (1 - F_d) at every view cosine; the reflection gives
    R_cycles per channel: the rough one's Fresnel columns A + C F_d (W
    times it), the smooth one's constant + weight F_d (specular.py; the
    untinted F_d gave R 0.70 / 1.00 x Cycles' in G / B at c = 1)."""
    from lightcuts_core.microfacet import fresnel as ggx_fresnel
    ior, tint = 1.45, (1.0, 0.3, 0.0)
    tinted = _principled_glass_terms(tint, rough, ior)
    white = _principled_glass_terms((1.0, 1.0, 1.0), rough, ior)
    c = np.array([1.0, 0.7, 0.3])
    r_c, t_c = _cycles_glass_fresnel(c, ior, tint)
    fd = specular_fresnel(c, np.full(3, ior))
    if rough == 0:
        t_tinted, t_white = tinted.transmission, white.transmission
    else:
        t_tinted, t_white = tinted.rough_transmission, white.rough_transmission
    # the refraction at cosine c: weight (1 - F_d(c)) (specular.py), per view
    for v in range(len(MUS)):
        np.testing.assert_allclose(t_tinted[v] * (1 - fd[:, None]) / t_white[v], t_c, rtol=1e-5)
        assert t_tinted[v, 2] > 1.03 * t_white[v, 2]        # (the untinted Fresnel gave 1)
    if rough > 0:
        for v in range(len(MUS)):
            g = lambda terms: ggx_fresnel(c.astype(np.float32), np.full(3, terms.ggx[v, 1], np.float32),  # noqa: E731
                                          *(np.repeat(terms.ggx[v:v + 1, j:j + 3], 3, 0) for j in (2, 5, 8)))
            w_ms = white.ggx[v, 8:11]            # W (C = W for the white glass)
            np.testing.assert_allclose(g(tinted), w_ms[None, :] * r_c, rtol=1e-4, atol=1e-6)
    else:
        assert white.transmission_reflection_constant is None
        for v in range(len(MUS)):
            r = tinted.transmission_reflection_constant[v] + tinted.transmission_reflection[v] * fd[:, None]
            np.testing.assert_allclose(r, r_c, rtol=1e-5, atol=1e-7)
            # energy: reflection + refraction without the transmission tint = 1, as Cycles'
            np.testing.assert_allclose(r + t_tinted[v] * (1 - fd[:, None]) / np.sqrt([0.9, 0.6, 0.3]), 1,
                                       rtol=1e-5)


def _btdf_moment(rough, mu, eta, dist, g, n=400):
    """The integral over the transmitted hemisphere of Cycles' microfacet
    BTDF eval (cosine included; bsdf_microfacet_eval of a glass closure,
    transmission: (1 - F) D G2 eta^2 |c_i c_o| / (n.wi |eta wo + wi|^2),
    G2 = 1 / (1 + Lambda(wi) + Lambda(wo))) times g(wo), of a view wi at
    cosine mu, by a midpoint grid in (theta, phi)."""
    a2 = rough ** 4
    wi = np.array([np.sqrt(1 - mu * mu), 0, mu])
    th = (np.arange(n) + 0.5) / n * (np.pi / 2)
    ph = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    t, p = np.meshgrid(th, ph, indexing="ij")
    wo = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), -np.cos(t)], -1).reshape(-1, 3)
    dom = (np.sin(t) * (np.pi / 2 / n) * (np.pi / n)).ravel()
    h = -(eta * wo + wi)
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    h *= np.sign(h[:, 2:3])
    ci, co = h @ wi, (wo * h).sum(1)
    k = len(ci)
    dists = np.full(k, dist)
    f = fresnel_dielectric(np.clip(ci, 0, 1), np.full(k, eta))
    lam = dielectric._lambda(np.full(k, a2), np.full(k, mu), dists) + dielectric._lambda(
        np.full(k, a2), np.abs(wo[:, 2]), dists)
    common = dielectric._d(np.full(k, a2), h[:, 2], dists) / mu * eta ** 2 * np.abs(ci * co) / (
        ((eta * wo + wi) ** 2).sum(1))
    ev = np.where((ci > 0) & (co < 0), (1 - f) * common / (1 + lam), 0)
    return float((ev * g(wo) * dom).sum())


@pytest.mark.parametrize("rough, mu", [(0.3, 0.9), (0.5, 0.5), (0.6, 0.3)])
def test_beckmann_refraction_samples_its_btdf(rough, mu):
    """Beckmann glass (Cycles' bsdf_microfacet_beckmann_glass_setup): the
    refraction rays through normals from Beckmann's visible normals
    (dielectric.sample_normals), weighted by refraction_weight with Cycles'
    approximate Lambda, average to the integral of Cycles' Beckmann BTDF
    eval, and of its cos^8 moment (the spread), within 0.5%; GGX's normals
    and weights (the engine before) are off the Beckmann moment by > 5% at
    roughness >= 0.5 (19% and 33% here)."""
    from lightcuts_core import microfacet as mf
    eta, k = 1.5, 200_000
    rng = np.random.default_rng(3)
    u1, u2 = rng.random(k), rng.random(k)

    def sampled(dist, g):
        a2 = np.full(k, rough ** 4)
        wo = np.tile([np.sqrt(1 - mu * mu), 0, mu], (k, 1))
        dd = np.full(k, dist)
        h = dielectric.sample_normals(wo, a2, dd, u1, u2)
        f = np.clip(fresnel_dielectric(np.clip((wo * h).sum(1), 0, 1), np.full(k, eta)), 0, 1)
        wt, ok = dielectric.refract(wo, h, np.full(k, eta))
        return float((np.where(ok, dielectric.refraction_weight(a2, wo[:, 2], wt[:, 2], f, dd), 0) * g(wt)).mean())

    for g in (lambda w: np.ones(len(w)), lambda w: np.abs(w[:, 2]) ** 8):
        q = _btdf_moment(rough, mu, eta, mf.DIST_BECKMANN, g)
        s = sampled(mf.DIST_BECKMANN, g)
        assert abs(s / q - 1) <= 0.005, (s, q)
    spread = lambda w: np.abs(w[:, 2]) ** 8  # noqa: E731
    q = _btdf_moment(rough, mu, eta, mf.DIST_BECKMANN, spread)
    if rough >= 0.5:
        assert abs(sampled(mf.DIST_GGX, spread) / q - 1) > 0.05
