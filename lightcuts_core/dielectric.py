"""Rough dielectric interfaces (Cycles' microfacet GGX glass: the Glass and
Refraction BSDFs and the Principled BSDF's transmission of roughness above
the mirror threshold) as the renderer needs them: the closure's energy
compensation and sampled refraction directions.

Walter, Marschner, Li & Torrance 2007's microfacet BTDF with GGX normals and
Heitz 2014's height-correlated Smith masking-shadowing, as Cycles 5.0.1
evaluates it (kernel/closure/bsdf_microfacet.h, bsdf_microfacet_eval and
_sample of a glass closure). For a view wo (n.wo > 0), a half vector h and
eta = n_t / n_i (ior entering the front face, 1 / ior leaving it):

    F           = F_d(wo.h, eta)                    (1 at total internal reflection)
    reflection  wi = 2 (wo.h) h - wo,               weight F   W G2 / G1(wo)
    refraction  wt = -wo / eta + ((wo.h) / eta - cos_t) h,  cos_t^2 = 1 - (1 - (wo.h)^2) / eta^2,
                                                    weight (1-F) W G2 / G1(wo)

(the Refraction BSDF, Cycles' refraction-only closure with
MicrofacetFresnel::NONE: no reflection, refraction weight W G2 / G1(wo),
F = 0 but for total internal reflection, W = 1: Cycles calls no energy
preservation for it; specular.py's transmission_fresnel q = 0 scales F)
for h sampled from the visible normals of the view (microfacet.sample_vndf;
weight = eval / pdf of both lobes summed), G2 / G1(wo) = (1 + Lambda(wo)) /
(1 + Lambda(wo) + Lambda(w)). The reflection is the GGX lobe of Fresnel
F_d(c, eta) that Lightcuts shades and the glossy rays sample (its Fresnel
coefficient C = W x the reflection colour, node_programs.Bundle.add_ggx); the
refraction is sampled here (specular.py), and the same BTDF is the
transmission lobe that Lightcuts shades with the lights behind the surface
("The transmission lobe", below).

The distribution (Cycles' Glass and Refraction BSDFs' menu): GGX (above;
Multiscatter GGX adds W) or Beckmann (Cycles' bsdf_microfacet_beckmann_
glass_setup / _refraction_setup): the same formulas with Beckmann's D and
Cycles' approximate Smith Lambda (microfacet.d_beckmann, lambda_beckmann),
h drawn from Beckmann's visible normals (microfacet.sample_beckmann_vndf,
as Cycles' microfacet_beckmann_sample_vndf), weight Cycles' eval / pdf
(1 - F) (1 + Lambda(wo)) / (1 + Lambda(wo) + Lambda(wt)) as for GGX (the
value its sampler returns for those normals), no energy compensation (W =
1: Cycles preserves energy for Multiscatter GGX only). The reflection is
then a Beckmann lobe (node_programs.Bundle.add_ggx's distribution). Distribution
codes are microfacet.DIST_GGX / DIST_BECKMANN, per ray.

W is Cycles' multiscatter compensation of a glass closure
(microfacet_ggx_preserve_energy, CLOSURE_BSDF_MICROFACET_GGX_GLASS_ID),
applied to both lobes:

    W = 1 + F_ms (1 - E) / E,   F_ms = F_ss E_avg / (1 - F_ss (1 - E_avg))

with E = E_glass(roughness, mu_o, eta) the directional albedo of the single-
scattering glass (reflection plus refraction, Fresnel included), E_avg its
cosine-weighted mean over mu, F_ss the closure's colour (Glass BSDF: its
Color; Principled: the transmission tint sqrt(Base Color)); white glass:
W = 1 / E. The tables are integrated here by quadrature on Cycles' grids
(16^3 roughness x mu x z, z = sqrt(|eta - 1| / (eta + 1)), eta of z: F0 =
z^4; the inverse table for eta < 1 reads z of 1 / eta) and read with the
same linear interpolation (as microfacet.py's albedo tables).
"""

from __future__ import annotations

import math

import numpy as np

from .microfacet import (DIST_BECKMANN, DIST_GGX, _grid, _lerp_index, _read_2d, d_beckmann, fresnel_dielectric,
                         ior_from_f0, lambda_beckmann, lambda_ggx)

_TABLE = 16
_E_SLICES: dict = {}      # (inverse, z index) -> (16 mu, 16 rough) E_glass
_EAVG_SLICES: dict = {}   # (inverse, z index) -> (16 rough,) E_avg
# quadrature of glass_albedo: visible normals (microfacet.sample_vndf) on a
# midpoint grid of G x G in (u1, u2); against 200,000 random samples within
# 0.3% (tests/core/test_dielectric.py; a D cos-distributed 512 x 32 grid
# was 1.1% off at roughness 0.8, mu 0.2, leaving the glass)
_G = 64
# glass_albedo's (K,) pairs in runs of this many, G x G samples each: a
# run's temporaries peak at 3.5 MiB (4 x 4,096 samples; a table slice's 256
# pairs at once: 225 MiB), the same CPU time
ALBEDO_RUN_PAIRS = 4


def glass_albedo(rough, mu, eta) -> np.ndarray:
    """(K,) E_glass (rough, mu, eta (K,)): the mean over the view's visible
    normals of F G2/G1 (reflection above the surface) + (1 - F) G2/G1
    (refraction below it), F = F_d(wo.h, eta). Each pair's mean is its own
    (the same values in runs of ALBEDO_RUN_PAIRS pairs as all at once)."""
    rough = np.asarray(rough, np.float64).reshape(-1)
    mu = np.broadcast_to(np.asarray(mu, np.float64).reshape(-1), rough.shape)
    eta = np.broadcast_to(np.asarray(eta, np.float64).reshape(-1), rough.shape)
    out = np.empty(rough.size)
    for i in range(0, rough.size, ALBEDO_RUN_PAIRS):
        run = slice(i, i + ALBEDO_RUN_PAIRS)
        out[run] = _glass_albedo_run(rough[run], mu[run], eta[run])
    return out


def _glass_albedo_run(rough, mu, eta) -> np.ndarray:
    """(K,) glass_albedo of K pairs at once: K G^2 samples."""
    from .microfacet import reflection_weight, sample_vndf
    k = rough.size
    g = (np.arange(_G) + 0.5) / _G
    u1, u2 = (np.tile(x.ravel(), k) for x in np.meshgrid(g, g))
    a2 = np.repeat(np.maximum(rough ** 4, 1e-12), _G * _G)
    m = np.repeat(np.maximum(mu, 1e-4), _G * _G)
    e = np.repeat(eta, _G * _G)
    wo = np.stack([np.sqrt(1 - m * m), np.zeros_like(m), m], axis=1)
    h = sample_vndf(wo, np.sqrt(a2), u1, u2)
    c = (wo * h).sum(1)
    f = np.clip(fresnel_dielectric(np.clip(c, 0, 1), e), 0, 1)
    wi = 2 * c[:, None] * h - wo                                      # reflection
    refl = reflection_weight(a2, m, wi[:, 2], f[:, None])[:, 0]
    wt, ok = refract(wo, h, e)
    refr = np.where(ok, refraction_weight(a2, m, wt[:, 2], f), 0.0)
    return np.clip((refl + refr).reshape(k, _G * _G).mean(1), 0, 1)


def _slice(inverse: bool, k: int) -> tuple:
    key = (bool(inverse), int(k))
    tab = _E_SLICES.get(key)
    if tab is None:
        z = min(max(k / (_TABLE - 1), 1e-4), 0.99)
        eta = float(ior_from_f0(z ** 4))                   # Cycles' ior_parametrization: F0 = z^4
        if inverse:
            eta = 1.0 / eta
        r = _grid(_TABLE)
        rr, mm = np.meshgrid(r, r)                         # rows: mu, columns: rough
        tab = glass_albedo(rr.ravel(), mm.ravel(), np.full(rr.size, eta)).reshape(_TABLE, _TABLE)
        mu = np.arange(_TABLE) / (_TABLE - 1)
        f = 2 * mu[:, None] * tab                          # E_avg = int 2 mu E dmu (trapezoids)
        _E_SLICES[key] = tab
        _EAVG_SLICES[key] = np.clip(0.5 * (f[1:] + f[:-1]).sum(axis=0) / (_TABLE - 1), 0, 1)
    return _E_SLICES[key], _EAVG_SLICES[key]


def glass_e(rough, mu, eta) -> tuple:
    """((P,) E_glass, (P,) E_avg) read from the tables at roughness rough,
    mu = n.wo and relative index eta (P,) (trilinear in z; the inverse
    table where eta < 1)."""
    rough = np.asarray(rough, np.float64).reshape(-1)
    mu = np.asarray(mu, np.float64).reshape(-1)
    eta = np.broadcast_to(np.asarray(eta, np.float64), rough.shape)
    inverse = eta < 1
    e_out = np.zeros(rough.shape)
    avg_out = np.zeros(rough.shape)
    ior = np.where(inverse, 1 / np.maximum(eta, 1e-6), eta)
    z = np.sqrt(np.abs((ior - 1) / (ior + 1)))
    z0, z1, tz = _lerp_index(z, _TABLE)
    for inv in (False, True):
        side = inverse == inv
        if not side.any():
            continue
        for k in np.unique(np.concatenate([z0[side], z1[side]])):
            w = side * (np.where(z0 == k, 1 - tz, 0.0) + np.where(z1 == k, tz, 0.0))
            rows = np.flatnonzero(w > 0)
            if rows.size == 0:
                continue
            tab, avg = _slice(inv, int(k))
            e_out[rows] += w[rows] * _read_2d(tab, rough[rows], mu[rows])
            i0, i1, t = _lerp_index(rough[rows], _TABLE)
            avg_out[rows] += w[rows] * (avg[i0] * (1 - t) + avg[i1] * t)
    return e_out, avg_out


def glass_weight(rough, mu, eta, fss) -> np.ndarray:
    """(P,3) W = 1 + F_ms (1 - E) / E of a glass closure (the module
    docstring; fss (P,3) its colour, saturated)."""
    e, e_avg = glass_e(rough, mu, eta)
    e = np.maximum(e, 1e-4)[:, None]
    e_avg = e_avg[:, None]
    fss = np.clip(np.asarray(fss, np.float64), 0, 1)
    fms = fss * e_avg / np.maximum(1 - fss * (1 - e_avg), 1e-6)
    return 1 + fms * (1 - e) / e


def refract(wo: np.ndarray, h: np.ndarray, eta: np.ndarray) -> tuple:
    """(wt (R,3) unit refraction directions, ok (R,) bool: not total internal
    reflection) of views wo (R,3) (towards the viewer) through microfacets
    of normals h (R,3), wo.h > 0, eta (R,) = n_t / n_i:

        c = wo.h, cos_t^2 = 1 - (1 - c^2) / eta^2,
        wt = -wo / eta + (c / eta - cos_t) h"""
    c = (wo * h).sum(1)
    sin2_t = (1 - c * c) / (eta * eta)
    ok = (sin2_t < 1) & (c > 0)
    cos_t = np.sqrt(np.clip(1 - sin2_t, 0, 1))
    wt = -wo / eta[:, None] + (c / eta - cos_t)[:, None] * h
    wt /= np.maximum(np.linalg.norm(wt, axis=1, keepdims=True), 1e-30)
    return wt, ok


def _lambda(a2, cos, dist) -> np.ndarray:
    """(R,) Smith's Lambda of each ray's distribution (dist (R,) codes or
    None: GGX): lambda_ggx, or Cycles' approximate lambda_beckmann."""
    lam = lambda_ggx(a2, cos)
    if dist is None:
        return lam
    b = np.asarray(dist) == DIST_BECKMANN
    return np.where(b, lambda_beckmann(a2, cos), lam) if b.any() else lam


def _d(a2, cos_h, dist) -> np.ndarray:
    """(R,) D(h) of each ray's distribution (cos_h = n.h > 0, else 0): GGX
    a2 / (pi (1 + (a2 - 1) cos_h^2)^2) or microfacet.d_beckmann."""
    ch = np.asarray(cos_h, np.float64)
    d = np.where(ch > 0, a2 / (math.pi * (1.0 + (a2 - 1.0) * ch * ch) ** 2), 0.0)
    if dist is None:
        return d
    b = np.asarray(dist) == DIST_BECKMANN
    return np.where(b & (ch > 0), d_beckmann(a2, ch), d) if b.any() else d


def sample_normals(wo_local, a2, dist, u1, u2) -> np.ndarray:
    """(R,3) float64 microfacet normals (local frame, z the normal) of the
    views wo_local (R,3) from their distribution's visible normals (dist
    (R,) codes or None: GGX; microfacet.sample_vndf or
    sample_beckmann_vndf, as Cycles samples its glass closures)."""
    from .microfacet import sample_lobe, sample_vndf
    a2 = np.asarray(a2, np.float64)
    if dist is None:
        return sample_vndf(wo_local, np.sqrt(a2), u1, u2)
    return sample_lobe(wo_local, a2, np.where(np.asarray(dist) == DIST_BECKMANN, DIST_BECKMANN, DIST_GGX), u1, u2)


def refraction_weight(a2, cos_o, cos_t, f, dist=None) -> np.ndarray:
    """(R,) the weight eval / pdf of a refraction through a VNDF-sampled
    microfacet, both glass lobes summed: (1 - F) G2 / G1(wo) =
    (1 - F) (1 + Lambda(wo)) / (1 + Lambda(wo) + Lambda(wt)); a2 (R,),
    cos_o = n.wo > 0, cos_t = n.wt (< 0 for a refraction, else weight 0),
    f (R,) F_d(wo.h, eta); dist (R,) the distribution codes (None: GGX;
    Beckmann: Cycles' approximate Lambda, the module docstring)."""
    a2 = np.asarray(a2, np.float64)
    ok = np.asarray(cos_t) < 0
    lam_o = _lambda(a2, np.asarray(cos_o, np.float64), dist)
    lam_t = _lambda(a2, np.where(ok, cos_t, 1.0).astype(np.float64), dist)
    return np.where(ok, (1 - np.asarray(f, np.float64)) * (1 + lam_o) / (1 + lam_o + lam_t), 0.0)


def refraction_pdf(a2, cos_o, cos_h, c_o, c_t, eta, f, dist=None) -> np.ndarray:
    """(R,) Cycles' pdf of a glass closure's refraction direction (its
    mixture pdf for Filter Glossy's min_ray_pdf; reflect_pdf = F):
    pdf = (1 - F) D(h) |c_o c_t| / (n.wo (c_t + c_o / eta)^2 (1 + Lambda(wo))),
    c_o = wo.h, c_t = wt.h; D and Lambda of dist (R,) (None: GGX)."""
    a2 = np.asarray(a2, np.float64)
    d = _d(a2, cos_h, dist)
    co = np.maximum(np.asarray(cos_o, np.float64), 1e-7)
    den = np.maximum((c_t + c_o / eta) ** 2, 1e-30)
    return (1 - f) * d * np.abs(c_o * c_t) / (co * den * (1 + _lambda(a2, co, dist)))


# ---------------------------------------------------------------------------
# The transmission lobe: the BTDF that Lightcuts shades
# ---------------------------------------------------------------------------
# Cycles lights a rough glass's BTDF by next-event estimation
# (bsdf_microfacet_eval of a glass closure with the light below the
# surface, cos_NO < 0): with eta the relative index of the hit (ior
# entering, 1 / ior leaving), wo the view (n.wo > 0) and wi the light (n.wi
# < 0), the generalized half vector H' = wo + eta wi (Walter et al. 2007,
# eq. 16) and h = -sign(n.H') H' / |H'| (n.h > 0),
#
#     M = f_t |n.wi| = eta^2 |wi.h| |wo.h| (1 - q F_d(wo.h)) D(h) G2 / (n.wo (wo.h + eta wi.h)^2)
#       = eta^2 |wi.H'| |wo.H'| (1 - q F_d) a2 G2 / (pi n.wo den^2),  den = a2 (n.H')^2 + |n x H'|^2
#
# (D = a2 |H'|^4 / (pi den^2), (wo.h + eta wi.h)^2 = |H'|^2), times the
# refraction rays' colour (surface.SurfaceSample.rough_transmission: the
# closure's colour and tint times its multiscatter weight W), 0 unless
# wo.h > 0 > wi.h (wi is the refraction of wo through h; the refraction rays
# sample exactly these pairs, dielectric.refract). The sampled refraction
# ray's weight (1 - q F) G2 / G1(wo) is M / pdf of its direction (pdf =
# G1(wo) (wo.h) D / n.wo x eta^2 |wi.h| / (wo.h + eta wi.h)^2), so the lobe
# and the rays share one BTDF.
#
# The renderer shades it as a point of its own (transmission_points): the
# glass point's position, its normals flipped to the far side (the lights
# there have n.wi > 0; the shadow rays leave from that side), its view, and
# a lobe row of distribution microfacet.DIST_GGX_TRANSMISSION with Fresnel
# columns A = colour, C = -q colour (microfacet.fresnel: A + C F_d(c, eta) =
# colour (1 - q F_d), evaluated at c = wo.h).
#
# Bound (bounds.distribution_d_bound, shading.ggx_table's K): for a
# refraction through h, |wo.h + eta wi.h| = |cos_o' - eta cos_t'| >= |eta -
# 1| (it decreases from the grazing or critical angle to normal incidence,
# where it is |1 - eta|), |wi.h| |wo.h| <= 1, D <= 1 / (pi a2) and G2 <= 1 /
# (1 + Lambda(wo)), so M <= colour K / (pi a2) with
#     K = eta^2 / ((eta - 1)^2 n.wo (1 + Lambda(wo)))
# over every light direction (the box trick about the far normal still
# bounds the receiver side: 0 where no light of a node is behind the glass).
#
# No lobe where |eta - 1| < TRANSMISSION_MIN_ETA_GAP (a near-index-matched
# interface: M is a near-delta, Cycles samples it as singular) or n.wo <
# shading.GGX_MIN_COS_O: there the refraction rays keep gathering the lights
# they see (specular.py).
TRANSMISSION_MIN_ETA_GAP = 1e-3


def transmission_eta(ior, entering) -> np.ndarray:
    """(P,) float64 eta = n_t / n_i of the hits: ior where the ray enters
    the front face, 1 / ior where it leaves."""
    ior = np.asarray(ior, np.float64)
    return np.where(np.asarray(entering, bool), ior, 1.0 / np.maximum(ior, 1e-6))


def transmission_lobe_rows(points, surf, entering) -> np.ndarray:
    """(H,) bool: the hits whose rough dielectric gets a transmission lobe
    (a rough_transmission weight > 0, n.wo >= GGX_MIN_COS_O, |eta - 1| >=
    TRANSMISSION_MIN_ETA_GAP); points the hits' ShadingPoints (normals
    faced to the view), surf their surface.SurfaceSample, entering (H,)
    bool the rays hit the front face."""
    from .shading import GGX_MIN_COS_O
    rough_t = getattr(surf, "rough_transmission", None)
    if rough_t is None:
        return np.zeros(len(points), bool)
    cos_o = (points.normal.astype(np.float64) * points.wo.astype(np.float64)).sum(1)
    eta = transmission_eta(surf.ior, entering)
    rows = ((np.asarray(rough_t).max(1) > 0) & (cos_o >= GGX_MIN_COS_O)
            & (np.abs(eta - 1) >= TRANSMISSION_MIN_ETA_GAP)
            & (np.asarray(surf.transmission_roughness, np.float64) > 0))
    dist = getattr(surf, "transmission_distribution", None)
    if dist is not None:
        rows &= (np.asarray(dist) == DIST_GGX) | (np.asarray(dist) == DIST_BECKMANN)
    return rows


def transmission_points(points, surf, entering, rows):
    """The transmission lobes' shading points (R,) of the hits ``rows``
    (transmission_lobe_rows; points, surf, entering as there): position and
    view of the hit, normal and geometric normal flipped (the far side), no
    diffuse lobe, a lobe row [a2 = roughness^4, eta, A = colour, B = 0, C =
    -q colour, E = 0, DIST_GGX_TRANSMISSION (Beckmann glass:
    DIST_BECKMANN_TRANSMISSION)] and rho_s = colour (the bound of
    its Fresnel factor, as a GGX point's). Unweighted (specular.py scales
    them by the path's throughput)."""
    from .microfacet import DIST_BECKMANN_TRANSMISSION, DIST_COLUMN, DIST_GGX_TRANSMISSION, GGX_COLUMNS
    from .shading import ShadingPoints
    rows = np.asarray(rows)
    colour = np.clip(np.asarray(surf.rough_transmission, np.float32)[rows], 0, None)
    q = (np.ones(rows.size, np.float32) if getattr(surf, "transmission_fresnel", None) is None
         else np.asarray(surf.transmission_fresnel, np.float32)[rows])
    lobe = np.zeros((rows.size, GGX_COLUMNS), np.float32)
    lobe[:, 0] = np.maximum(np.asarray(surf.transmission_roughness, np.float64)[rows] ** 4, 1e-12)
    lobe[:, 1] = transmission_eta(np.asarray(surf.ior)[rows], np.asarray(entering)[rows])
    lobe[:, 2:5] = colour
    lobe[:, 8:11] = -q[:, None] * colour
    dist = getattr(surf, "transmission_distribution", None)
    beckmann = np.zeros(rows.size, bool) if dist is None else np.asarray(dist)[rows] == DIST_BECKMANN
    lobe[:, DIST_COLUMN] = np.where(beckmann, DIST_BECKMANN_TRANSMISSION, DIST_GGX_TRANSMISSION)
    return ShadingPoints(points.position[rows], -points.normal[rows], -points.geo_normal[rows], points.wo[rows],
                         np.zeros((rows.size, 3), np.float32), colour, np.zeros(rows.size, np.float32),
                         object=None if points.object is None else points.object[rows], ggx=lobe)


def transmission_k(eta, cos_o, lam_o, beckmann=None) -> np.ndarray:
    """(R,) the transmission lobe's bound factor K = eta^2 / ((eta - 1)^2
    n.wo (1 + Lambda(wo))) (M <= colour K D_max, the section's comment);
    eta, cos_o = n.wo > 0 (of the view side), lam_o (R,); beckmann (R,)
    bool or None: Beckmann rows, whose approximate Lambda(wi) dips to
    microfacet.BECKMANN_LAMBDA_MIN (G2 <= 1 / (1 + Lambda(wo) + that))."""
    from .microfacet import BECKMANN_LAMBDA_MIN
    eta = np.asarray(eta, np.float64)
    gap = np.maximum((eta - 1) ** 2, TRANSMISSION_MIN_ETA_GAP ** 2)
    lam = np.asarray(lam_o, np.float64)
    if beckmann is not None:
        lam = np.where(beckmann, lam + BECKMANN_LAMBDA_MIN, lam)
    return eta * eta / (gap * np.maximum(np.asarray(cos_o, np.float64), 1e-4) * (1 + lam))


def transmission_mg(t, n, wo, wx, wy, wz, cos_i, a2=None) -> np.ndarray:
    """(R,3) float32 M of R (transmission lobe, light) pairs (the section's
    comment), the light's cosine included: t (R,24) their points'
    shading.ggx_table rows (t[:, 14] = n.wo of the view side, t[:, 15] =
    Lambda(wo)), n (R,3) the far-side normals, wo (R,3) the views, (wx, wy,
    wz) the unit directions to the lights, cos_i (R,) = n.wi (0 where <= 0),
    a2 (R,) the pairs' a2 instead of the points' (widened lobes). Rows of
    distribution DIST_BECKMANN_TRANSMISSION (t[:, 23]) take Cycles'
    Beckmann D = exp(-tan^2 / a2) / (pi a2 cos^4) and approximate Lambda:
    M = eta^2 |wi.H'| |wo.H'| F D G2 / (n.wo |H'|^4)."""
    from .microfacet import DIST_BECKMANN_TRANSMISSION, fresnel, lambda_beckmann
    from .shading import ONE, half_vector_terms, scale_rows
    if a2 is None:
        a2 = np.ascontiguousarray(t[:, 0])
    eta = t[:, 1]
    # H' = wo + eta wi
    hx = wo[:, 0] + eta * wx
    hy = wo[:, 1] + eta * wy
    hz = wo[:, 2] + eta * wz
    nh, s2, hh = half_vector_terms(n, hx, hy, hz)
    den = a2 * nh * nh + s2
    woh = wo[:, 0] * hx + wo[:, 1] * hy + wo[:, 2] * hz          # wo.H'
    wih = wx * hx + wy * hy + wz * hz                            # wi.H'
    # h = -sign(n.H') H' / |H'|: wo.h > 0 > wi.h  <=>  (wo.H') (n.H') < 0 < (wi.H') (n.H')
    lit = (cos_i > 0) & (den > 0) & (hh > 0) & (t[:, 16] > 0) & (woh * nh < 0) & (wih * nh > 0)
    den = np.where(lit, den, ONE)
    ci = np.where(lit, cos_i, ONE)
    lam_i = np.float32(0.5) * (np.sqrt(1 + a2 * np.maximum(1 / (ci * ci) - 1, 0)) - 1)
    g2 = 1 / (1 + t[:, 15] + lam_i)
    # c = wo.h = |wo.H'| / |H'|
    c = np.abs(woh) / np.sqrt(np.where(lit, hh, ONE))
    np.clip(c, 0, 1, out=c)
    f = fresnel(c, eta, t[:, 2:5], t[:, 5:8], t[:, 8:11], t[:, 11:14])
    # M = eta^2 |wi.H'| |wo.H'| F a2 G2 / (pi n.wo den^2)
    scalar = eta * eta * np.abs(wih) * np.abs(woh) * a2 * g2 / (
        np.float32(np.pi) * np.maximum(t[:, 14], np.float32(1e-4)) * den * den)
    b = np.flatnonzero(t[:, 23] == DIST_BECKMANN_TRANSMISSION)
    if b.size:
        # D / |H'|^4 = exp(-s2 / (a2 (n.H')^2)) / (pi a2 (n.H')^4) (tan^2 = s2 / (n.H')^2, cos^4 = (n.H')^4 / |H'|^4)
        ab, nb = np.take(a2, b), np.take(nh, b) ** 2
        nb = np.where(np.take(lit, b), nb, ONE)
        with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
            d_h4 = np.exp(-np.take(s2, b) / (ab * nb)) / (np.float32(np.pi) * ab * nb * nb)
        g2b = 1 / (1 + t[b, 15] + lambda_beckmann(ab, np.take(ci, b)))
        scalar[b] = (np.take(eta, b) ** 2 * np.abs(np.take(wih, b)) * np.abs(np.take(woh, b)) * d_h4 * g2b
                     / np.maximum(t[b, 14], np.float32(1e-4)))
    scalar *= lit
    return scale_rows(f.astype(np.float32), scalar.astype(np.float32))
