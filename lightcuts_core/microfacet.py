"""The GGX (Trowbridge-Reitz) microfacet lobe as Cycles shades its glossy
closures (Principled BSDF specular and metallic layers, Glossy BSDF), and
the per-point terms the renderer needs of it.

Walter, Marschner, Li & Torrance 2007 ("Microfacet Models for Refraction
through Rough Surfaces"), with Heitz 2014's height-correlated Smith
masking-shadowing; the multiple-scattering energy of Kulla & Conty 2017
("Revisiting Physically Based Shading at Imageworks"). For a shading point
of normal n, view wo and a light in direction wi (alpha = roughness^2,
a2 = alpha^2, h = (wi + wo) / |wi + wo|):

    D(h)        = a2 / (pi (a2 cos^2 + sin^2)^2)          cos = n.h
    Lambda(w)   = (sqrt(1 + a2 tan^2(n, w)) - 1) / 2
    G2          = 1 / (1 + Lambda(wo) + Lambda(wi))
    M           = W F(wi.h) D G2 / (4 n.wo)                (n.wi > 0, n.wo > 0)

M is the material term with the light's cosine included (Cycles' eval of
a microfacet closure). The Fresnel factor of a point is, per channel,

    F(c) = A + B (1 - c)^5 + C F_d(c, eta) - E c (1 - c)^6

with F_d the unpolarised dielectric Fresnel reflectance of relative index
eta: a Principled dielectric layer (IOR eta, specular tint T, F0 = f0 T)
is Cycles' generalised Schlick remap ``mix(f0 T, 1, (F_d - f0) / (1 -
f0))``: C = (1 - f0 T) / (1 - f0), A = f0 T - C f0; a metal (F82-tint of
Kutz et al. 2021, tint T82) is Schlick's ``mix(F0, 1, (1 - c)^5)`` minus
E c (1-c)^6: A = F0, B = 1 - F0, E = f82_tint_b(F0, T82); a Glossy BSDF of
colour K is A = K. The weight W (folded into A, B, C) is
Cycles' multiscatter GGX compensation at the view,

    W = 1 + F_ms (1 - E(mu_o)) / E(mu_o),   F_ms = F_ss E_avg / (1 - F_ss (1 - E_avg))

with E the directional albedo of the lobe for F = 1, E_avg its cosine-
weighted mean and F_ss the lobe's hemispherical mean Fresnel.

The albedo tables (E, E_avg and the mean remap factor of the Principled
dielectric layer) are integrated here by quadrature on Cycles' own grids
(32 x 32 roughness x mu for E, 16^3 roughness x mu x z for the remap, z =
sqrt((eta - 1) / (eta + 1))) and read with the same linear interpolation,
so that the layer weights agree with Cycles' to the tables' precision.
A process reads them from the file ggx_tables.py ships (integrated once by
tools/make_ggx_tables.py; ~1 ms instead of ~1.3 s) and integrates them here
only when that file cannot be used (with a warning).
"""

from __future__ import annotations

import math

import numpy as np

from . import ggx_tables

INV_PI = 1.0 / math.pi

# A (P,) GGX lobe is rendered; rows of ShadingPoints.ggx (see shading.py)
GGX_COLUMNS = 15  # a2, eta, A (3), B (3), C (3), E (3), distribution
# The lobe's microfacet distribution (column DIST_COLUMN of a lobe row; rows
# of 14 columns are GGX): Cycles 5.0.1's Glossy BSDF menu and the Metallic
# BSDF's (the functions at the end of this module).
DIST_COLUMN = 14
DIST_GGX, DIST_BECKMANN, DIST_ASHIKHMIN_SHIRLEY = 0, 1, 2
# A rough dielectric's transmission lobe (dielectric.py, "The transmission
# lobe"): a point on the far side of a glass hit whose lobe is Cycles' GGX
# glass BTDF, lit by the lights behind the surface.
DIST_GGX_TRANSMISSION = 3
# (Beckmann glass's: D and Cycles' approximate Lambda of Beckmann)
DIST_BECKMANN_TRANSMISSION = 4
TRANSMISSION_DISTS = (DIST_GGX_TRANSMISSION, DIST_BECKMANN_TRANSMISSION)


def fresnel_dielectric(c, eta):
    """Unpolarised Fresnel reflectance of a dielectric interface of relative
    index eta > 0 at incidence cosine c (arrays; 1 at total internal
    reflection): with g^2 = eta^2 - 1 + c^2,
    F = 1/2 ((g - c)/(g + c))^2 (1 + ((c (g + c) - 1)/(c (g - c) + 1))^2)."""
    c = np.abs(c)
    g2 = eta * eta - 1 + c * c
    g = np.sqrt(np.maximum(g2, 0))
    a = (g - c) / np.maximum(g + c, 1e-30)
    b = (c * (g + c) - 1) / np.maximum(c * (g - c) + 1, 1e-30)
    return np.where(g2 > 0, 0.5 * a * a * (1 + b * b), 1.0)


def f0_from_ior(eta):
    """Normal-incidence reflectance ((eta - 1) / (eta + 1))^2."""
    return ((eta - 1) / (eta + 1)) ** 2


def ior_from_f0(f0):
    """The IOR of normal reflectance f0 (f0 clamped to [0, 0.99], as Cycles)."""
    s = np.sqrt(np.clip(f0, 0.0, 0.99))
    return (1 + s) / (1 - s)


def dielectric_fss(eta):
    """Hemispherical mean of the dielectric Fresnel, int 2 c F_d(c) dc, by
    Kulla & Conty's (2017) fit for eta >= 1 (Cycles' fresnel_dielectric_Fss)."""
    return (eta - 1) / (4.08567 + 1.00071 * eta)


def lambda_ggx(a2, cos):
    """Smith's Lambda of GGX, (sqrt(1 + a2 (1/cos^2 - 1)) - 1) / 2."""
    t2 = np.maximum(1.0 / np.maximum(cos * cos, 1e-30) - 1.0, 0.0)
    return 0.5 * (np.sqrt(1.0 + a2 * t2) - 1.0)


# ---------------------------------------------------------------------------
# albedo tables by quadrature
# ---------------------------------------------------------------------------
# quadrature: GGX-distributed half vectors (xi), azimuth (phi, half circle);
# against 192 x 48: E within 0.005 (0.4 s for the 32 x 32 table)
_NXI, _NPHI = 128, 16


def _half_vectors(alpha2):
    """Quadrature over half vectors h distributed as D(h) cos(theta_h): for
    each alpha2 (K,) the (K, NXI, NPHI) cos/sin of theta_h and cos/sin of
    phi (tan^2 theta_h = a2 xi / (1 - xi), xi at midpoints)."""
    xi = (np.arange(_NXI) + 0.5) / _NXI
    t2 = alpha2[:, None] * xi[None, :] / (1 - xi[None, :])
    ch = 1 / np.sqrt(1 + t2)
    sh = np.sqrt(t2) * ch
    phi = (np.arange(_NPHI) + 0.5) * (math.pi / _NPHI)   # symmetric about the view plane
    return ch[:, :, None], sh[:, :, None], np.cos(phi)[None, None, :]


def _lobe_samples(rough, mu):
    """For pairs (rough, mu) (K,): the quadrature's (K, NXI, NPHI) arrays
    c_vh = wo.h, cos_i = n.wi, and the VNDF weight G1(wo) (wo.h) / (mu cos_h)
    of each half vector (wo = (sqrt(1 - mu^2), 0, mu), wi = 2 (wo.h) h - wo)."""
    a2 = np.maximum(np.asarray(rough, np.float64) ** 4, 1e-12)
    mu = np.maximum(np.asarray(mu, np.float64), 1e-4)
    ch, sh, cp = _half_vectors(a2)
    so = np.sqrt(1 - mu * mu)[:, None, None]
    m = mu[:, None, None]
    c_vh = so * sh * cp + m * ch
    cos_i = 2 * c_vh * ch - m
    lam_o = lambda_ggx(a2[:, None, None], m)
    vndf = np.maximum(c_vh, 0) / (m * ch) / (1 + lam_o)
    return a2[:, None, None], m, c_vh, cos_i, vndf, lam_o


def _albedo(rough, mu):
    """E(rough, mu): directional albedo of single-scattering GGX with F = 1,
    int D G2 / (4 mu) dw_i = E_h[G2 (wo.h) / (mu cos_h)] over D cos_h."""
    a2, m, c_vh, cos_i, vndf, lam_o = _lobe_samples(rough, mu)
    ok = (cos_i > 0) & (c_vh > 0)
    lam_i = lambda_ggx(a2, np.where(ok, cos_i, 1.0))
    g2_over_g1 = (1 + lam_o) / (1 + lam_o + lam_i)
    e = np.where(ok, vndf * g2_over_g1, 0.0).mean(axis=(1, 2))
    return np.clip(e, 0, 1)


def _remap_s(rough, mu, eta):
    """Cycles' ggx_gen_schlick_ior_s: the mean over visible normals (of the
    view, wi above the horizon) of s = (F_d(wo.h, eta) - F0) / (1 - F0)."""
    a2, m, c_vh, cos_i, vndf, _ = _lobe_samples(rough, mu)
    eta = np.asarray(eta, np.float64)[:, None, None]
    f0 = f0_from_ior(eta)
    s = np.clip((fresnel_dielectric(np.clip(c_vh, 0, 1), eta) - f0) / (1 - f0), 0, 1)
    ok = (cos_i > 0) & (c_vh > 0)
    return np.clip(np.where(ok, vndf * s, 0.0).mean(axis=(1, 2)), 0, 1)


# the tables' (K,) pairs in runs of this many (32 x 2,048 quadrature samples:
# the E table's build peaks at 3.6 MiB; its 1,024 pairs at once: 114 MiB)
TABLE_RUN_PAIRS = 32


def _in_runs(quadrature, *pairs) -> np.ndarray:
    """(K,) quadrature(*pairs) over the (K,) pairs in runs of TABLE_RUN_PAIRS
    (each pair's mean is its own: the same values as all at once)."""
    out = np.empty(np.asarray(pairs[0]).size)
    for i in range(0, out.size, TABLE_RUN_PAIRS):
        out[i:i + TABLE_RUN_PAIRS] = quadrature(*(np.asarray(p)[i:i + TABLE_RUN_PAIRS] for p in pairs))
    return out


_E_TABLE = None         # (32 mu, 32 rough)
_EAVG_TABLE = None      # (32 rough,)
_S_TABLES: dict = {}    # z index -> (16 mu, 16 rough)
E_SIZE, S_SIZE = 32, 16   # the grids: E (mu x rough), the remap (z x mu x rough)


def _grid(n):
    return np.clip(np.arange(n) / (n - 1), 1e-4, 1.0)


def integrate_e_tables():
    """(E (32 mu, 32 rough), E_avg (32 rough,)) by quadrature (~0.2 s)."""
    r = _grid(E_SIZE)
    rr, mm = np.meshgrid(r, r)                     # rows: mu, columns: rough
    e = _in_runs(_albedo, rr.ravel(), mm.ravel()).reshape(E_SIZE, E_SIZE)
    # E_avg = int 2 mu E(mu) dmu (trapezoids over the table's mu)
    mu = np.arange(E_SIZE) / (E_SIZE - 1)
    f = 2 * mu[:, None] * e
    e_avg = np.clip(0.5 * (f[1:] + f[:-1]).sum(axis=0) / (E_SIZE - 1), 0, 1)
    return e, e_avg


def integrate_s_slice(k):
    """(16 mu, 16 rough) remap slice k of z = k / 15 by quadrature (~0.07 s)."""
    z = min(max(k / (S_SIZE - 1), 1e-4), 0.99)
    eta = float(ior_from_f0(z ** 4))            # Cycles' ior_parametrization: F0 = z^4
    r = _grid(S_SIZE)
    rr, mm = np.meshgrid(r, r)
    return _in_runs(_remap_s, rr.ravel(), mm.ravel(), np.full(rr.size, eta)).reshape(S_SIZE, S_SIZE)


def _e_tables():
    global _E_TABLE, _EAVG_TABLE
    if _E_TABLE is None:
        shipped = ggx_tables.shipped()
        _E_TABLE, _EAVG_TABLE = (shipped.e, shipped.e_avg) if shipped is not None else integrate_e_tables()
    return _E_TABLE, _EAVG_TABLE


def _lerp_index(x, n):
    """Cycles' lookup_table_read: x in [0, 1] on n samples -> (i0, i1, t)."""
    f = np.clip(np.asarray(x, np.float64), 0, 1) * (n - 1)
    i0 = np.minimum(np.floor(f).astype(np.int64), n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    return i0, i1, f - i0


def _read_2d(table, x, y):
    """Bilinear read of table (ny, nx) at x (columns), y (rows) in [0, 1]."""
    ny, nx = table.shape
    x0, x1, tx = _lerp_index(x, nx)
    y0, y1, ty = _lerp_index(y, ny)
    a = table[y0, x0] * (1 - tx) + table[y0, x1] * tx
    b = table[y1, x0] * (1 - tx) + table[y1, x1] * tx
    return a * (1 - ty) + b * ty


def albedo_e(rough, mu):
    """(P,) E(rough, mu) of the ggx_E table (roughness, not alpha)."""
    return _read_2d(_e_tables()[0], rough, mu)


def albedo_e_avg(rough):
    """(P,) E_avg(rough) of the ggx_Eavg table."""
    table = _e_tables()[1]
    i0, i1, t = _lerp_index(rough, table.shape[0])
    return table[i0] * (1 - t) + table[i1] * t


def _s_slice(k):
    tab = _S_TABLES.get(k)
    if tab is None:
        shipped = ggx_tables.shipped()
        tab = shipped.s[k] if shipped is not None else integrate_s_slice(k)
        _S_TABLES[k] = tab
    return tab


def remap_s(rough, mu, eta):
    """(P,) the Principled dielectric layer's mean remap factor s (Cycles'
    ggx_gen_schlick_ior_s, read trilinearly at z = sqrt(|eta - 1| / (eta +
    1))). The distinct z cells are few per material."""
    rough = np.asarray(rough, np.float64)
    mu = np.asarray(mu, np.float64)
    z = np.sqrt(np.abs((np.asarray(eta, np.float64) - 1) / (np.asarray(eta, np.float64) + 1)))
    z0, z1, tz = _lerp_index(z, 16)
    out = np.zeros(rough.shape, np.float64)
    for k in np.unique(np.concatenate([z0, z1])):
        w = np.where(z0 == k, 1 - tz, 0.0) + np.where(z1 == k, tz, 0.0)
        rows = np.flatnonzero(w > 0)
        if rows.size:
            out[rows] += w[rows] * _read_2d(_s_slice(int(k)), rough[rows], mu[rows])
    return out


def multiscatter_weight(rough, mu, fss):
    """(P,3) Cycles' multiscatter GGX weight W = 1 + F_ms (1 - E) / E at the
    view (rough (P,), mu (P,), fss (P,3) the lobe's mean Fresnel)."""
    e = np.maximum(albedo_e(rough, mu), 1e-4)[:, None]
    e_avg = albedo_e_avg(rough)[:, None]
    fss = np.asarray(fss, np.float64)
    fms = fss * e_avg / np.maximum(1 - fss * (1 - e_avg), 1e-6)
    return 1 + fms * (1 - e) / e


def fresnel(c, eta, a, b, cc, e=None, terms=(True, True, True)):
    """(R,3) F(c) = A + B (1 - c)^5 + C F_d(c, eta) - E c (1 - c)^6, clamped
    to >= 0 (c (R,) in [0, 1], eta (R,), a, b, cc, e (R,3)). terms: whether
    any B, C, E may be non-zero (False: that coefficient is 0 in every row,
    e.g. a Glossy BSDF's F = A, and its term is skipped: + 0 changes no
    value)."""
    has_b, has_c, has_e = terms
    s = 1 - c
    s5 = s * s
    s5 *= s5
    s5 *= s
    fd = np.clip(fresnel_dielectric(c, eta), 0, 1).astype(np.float32) if has_c else None
    es = None if e is None or not has_e else c * s5 * s
    # Column by column (R,) (broadcasting s5[:, None] over (R,3) rows makes
    # numpy loop over rows of 3, ~3x slower), the same operations per
    # element as out = a + b s5; out += cc fd; out -= e c s5 s.
    out = np.empty(a.shape, np.result_type(a, b, s5), order="F")
    for k in range(a.shape[1]):
        if has_b:
            o = np.multiply(b[:, k], s5, out=out[:, k])
            o += a[:, k]
        else:
            o = out[:, k]
            o[:] = a[:, k]
        if fd is not None:
            o += cc[:, k] * fd
        if es is not None:
            o -= e[:, k] * es
    return np.maximum(out, 0, out=out)


def f82_tint_b(f0, tint):
    """(P,3) B of the F82-tint model (Kutz et al. 2021): the Schlick
    Fresnel at cos = 1/7 times the tint, F(1/7) = Schlick(1/7) T:
    B = Schlick(1/7) (7 / (f^6)) (1 - T), f = 6/7."""
    f = 6.0 / 7.0
    f5 = f ** 5
    return (f0 + (1 - f0) * f5) * (7.0 / (f5 * f)) * (1 - tint)


# ---------------------------------------------------------------------------
# sampling reflection directions (the glossy bounce, specular.py)
# ---------------------------------------------------------------------------
def sample_vndf(wo_local, alpha, u1, u2):
    """(R,3) float64 half vectors h (local frame, z the normal) distributed
    as the visible normals of an isotropic GGX lobe of width alpha (R,)
    seen from wo_local (R,3) (z > 0), from uniform u1, u2 (R,) in [0, 1):
    Dupuy & Benyoub 2023's spherical caps (Cycles' microfacet_ggx_sample_vndf
    samples the same density, Heitz 2018's D_wo(h) = G1(wo) max(0, wo.h) D(h) / (n.wo)).

        v = normalise(alpha wo_x, alpha wo_y, wo_z)       (the hemisphere configuration)
        z = (1 - u2) (1 + v_z) - v_z, phi = 2 pi u1       (a point of the cap of the sphere)
        c = (sqrt(1 - z^2) cos phi, sqrt(1 - z^2) sin phi, z)
        h = normalise(alpha (c + v)_x, alpha (c + v)_y, (c + v)_z)
    """
    a = np.asarray(alpha, np.float64)[:, None]
    v = np.asarray(wo_local, np.float64) * np.concatenate([a, a, np.ones_like(a)], axis=1)
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-30)
    z = (1 - np.asarray(u2, np.float64)) * (1 + v[:, 2]) - v[:, 2]
    s = np.sqrt(np.clip(1 - z * z, 0, 1))
    phi = 2 * math.pi * np.asarray(u1, np.float64)
    c = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1) + v
    h = c * np.concatenate([a, a, np.ones_like(a)], axis=1)
    return h / np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-30)


def reflection_weight(a2, cos_o, cos_i, f):
    """(R,3) the weight f cos_i / pdf of a reflection sampled by sample_vndf:
    with pdf = D_wo(h) / (4 wo.h) and f cos_i = F D G2 / (4 n.wo),

        weight = F G2 / G1(wo) = F (1 + Lambda(wo)) / (1 + Lambda(wo) + Lambda(wi))

    a2 (R,) = alpha^2, cos_o = n.wo, cos_i = n.wi (R,) (0 where wi is below
    the normal: weight 0), f (R,3) the Fresnel factor F(wi.h) (the point's,
    its multiscatter weight included)."""
    a2 = np.asarray(a2, np.float64)
    ok = np.asarray(cos_i) > 0
    lam_o = lambda_ggx(a2, np.asarray(cos_o, np.float64))
    lam_i = lambda_ggx(a2, np.where(ok, cos_i, 1.0).astype(np.float64))
    g = np.where(ok, (1 + lam_o) / (1 + lam_o + lam_i), 0.0)
    return np.asarray(f, np.float64) * g[:, None]


# ---------------------------------------------------------------------------
# Filter Glossy (Cycles' Light Paths > Caustics > Filter Glossy, blur_glossy)
# ---------------------------------------------------------------------------
# Cycles 5.0.1's rule (scene/integrator.cpp, kernel/integrator/path_state.h,
# shade_surface.h, surface_shader.h surface_shader_prepare_closures,
# closure/bsdf.h bsdf_blur -> bsdf_microfacet_blur):
#   filter_glossy = 1 / blur_glossy            (FLT_MAX when blur_glossy = 0: off)
#   min_ray_pdf   = FLT_MAX at the camera; after every scattering that is not
#                   transparent, min_ray_pdf = min(min_ray_pdf, pdf), pdf the
#                   MIS mixture pdf of all the point's closures in the sampled
#                   direction (singular closures: 1e6, so mirror and sharp-glass
#                   bounces leave it as it is)
#   at the next surface, before its lights or its bounce:
#     blur_pdf = filter_glossy * min_ray_pdf
#     if blur_pdf < 1: blur_roughness = 0.5 sqrt(1 - blur_pdf) and every
#       microfacet closure (GGX reflection, glass, the Principled layers,
#       singular ones too) gets alpha = max(alpha, blur_roughness); its
#       weights (multiscatter energy, layer albedos) are kept as set up
#       (Cycles: "TODO: Recompute energy preservation after blur?"). Diffuse
#       closures are untouched.
def filter_glossy(blur_glossy: float) -> float:
    """Cycles' kernel filter_glossy of the Blender setting blur_glossy (>= 0):
    1 / blur_glossy, inf when 0 (no blur)."""
    b = float(blur_glossy)
    return math.inf if b == 0.0 else 1.0 / b


def blur_alpha(filter_value: float, min_ray_pdf: np.ndarray) -> np.ndarray:
    """(R,) float64 the alpha floor of the lobes a ray's hit gets (0: no
    blur): with blur_pdf = filter_glossy * min_ray_pdf,
    0.5 sqrt(1 - blur_pdf) where blur_pdf < 1 (the rule above)."""
    m = np.asarray(min_ray_pdf, np.float64)
    if not math.isfinite(filter_value):
        return np.zeros(m.shape)
    with np.errstate(invalid="ignore", over="ignore"):
        blur_pdf = np.where(np.isfinite(m), filter_value * m, np.inf)
    return np.where(blur_pdf < 1.0, 0.5 * np.sqrt(np.clip(1.0 - blur_pdf, 0.0, 1.0)), 0.0)


def blur_lobes(ggx: np.ndarray | None, exponent: np.ndarray, alpha_floor: np.ndarray | None):
    """(ggx, exponent) of P points' glossy lobes blurred to the alpha floor
    (P,) (blur_alpha; None or 0: unchanged): a GGX row (a2 > 0, ggx (P,14))
    gets a2 = max(alpha, floor)^2 (its Fresnel coefficients kept, as Cycles
    keeps the closure's weights); a Phong lobe (exponent > 0, the GGX lobe of
    alpha with n = 2 / alpha^2 - 2, ARCHITECTURE.md) gets
    n = min(n, 2 / floor^2 - 2). Copies; the inputs are not modified."""
    if alpha_floor is None:
        return ggx, exponent
    floor = np.asarray(alpha_floor, np.float64)
    rows = floor > 0
    if not rows.any():
        return ggx, exponent
    if ggx is not None:
        lobe = rows & (ggx[:, 0] > 0)
        if lobe.any():
            ggx = ggx.copy()
            ggx[lobe, 0] = np.maximum(ggx[lobe, 0].astype(np.float64), floor[lobe] ** 2).astype(np.float32)
    phong = rows & (exponent > 0)
    if phong.any():
        exponent = np.array(exponent, np.float32, copy=True)
        cap = 2.0 / np.maximum(floor[phong], 1e-6) ** 2 - 2.0
        exponent[phong] = np.minimum(exponent[phong], np.maximum(cap, 0.0)).astype(np.float32)
    return ggx, exponent


def reflection_pdf(a2, cos_o, cos_h):
    """(R,) float64 the solid-angle pdf of a reflection direction sampled by
    sample_vndf (Cycles' microfacet pdf of the direction):
    pdf = G1(wo) D(h) / (4 n.wo), G1 = 1 / (1 + Lambda(wo)),
    D(h) = a2 / (pi (1 + (a2 - 1) cos_h^2)^2) for cos_h = n.h > 0, else 0."""
    a2 = np.asarray(a2, np.float64)
    ch = np.asarray(cos_h, np.float64)
    d = np.where(ch > 0, a2 / (math.pi * (1.0 + (a2 - 1.0) * ch * ch) ** 2), 0.0)
    co = np.maximum(np.asarray(cos_o, np.float64), 1e-7)
    return d / (4.0 * co * (1.0 + lambda_ggx(a2, co)))


# ---------------------------------------------------------------------------
# Beckmann and Ashikhmin-Shirley lobes (the Glossy BSDF's distribution menu,
# the Metallic BSDF's Beckmann) as Cycles 5.0.1 evaluates them: kernel/
# closure/bsdf_microfacet.h (bsdf_D, bsdf_lambda of MicrofacetType::BECKMANN;
# its eval and VNDF pdf) and bsdf_ashikhmin_shirley.h (Ashikhmin & Shirley
# 2000). Neither gets an energy compensation (svm/closure.h: only Multiscatter
# GGX calls the preserve-energy set-up). A lobe row's DIST_COLUMN says which
# (lobe_distribution); rows keep GGX's Fresnel columns.
# ---------------------------------------------------------------------------
def lobe_distribution(ggx: np.ndarray) -> np.ndarray:
    """(P,) int8 the distribution codes (DIST_GGX, DIST_BECKMANN,
    DIST_ASHIKHMIN_SHIRLEY) of lobe rows ggx (P,14|15); rows of 14 columns
    are GGX."""
    g = np.asarray(ggx)
    if g.ndim != 2 or g.shape[1] <= DIST_COLUMN:
        return np.zeros(g.shape[0], np.int8)
    return np.rint(g[:, DIST_COLUMN]).astype(np.int8)


def concat_lobes(parts) -> np.ndarray:
    """The lobe rows of ``parts`` (each (P_k, 14 | 15) float32, None: P_k rows
    of no lobe given as an int) stacked; rows of 14 columns (GGX) padded with
    distribution 0 to GGX_COLUMNS."""
    rows = [np.zeros((p, GGX_COLUMNS), np.float32) if isinstance(p, (int, np.integer)) else np.asarray(p, np.float32)
            for p in parts]
    rows = [r if r.shape[1] == GGX_COLUMNS else np.pad(r, ((0, 0), (0, GGX_COLUMNS - r.shape[1]))) for r in rows]
    return np.concatenate(rows)


# Cycles' Beckmann Lambda is the rational approximation of Heitz 2014 (below
# eq. 69; Walter et al. 2007 eq. 27 for G1): with a = 1 / (alpha tan theta),
# Lambda = (1 - 1.259 a + 0.396 a^2) / (3.535 a + 2.181 a^2) for a < 1.6, else
# 0. The numerator has both roots in [1.548, 1.632], so Lambda dips to about
# -6.2e-5 near a = 1.59: the bounds use BECKMANN_LAMBDA_MIN below that minimum
# (G2 = 1 / (1 + Lambda_o + Lambda_i) <= 1 / (1 + Lambda_o + BECKMANN_LAMBDA_MIN)).
BECKMANN_LAMBDA_MIN = -1e-4


def lambda_beckmann(a2, cos):
    """Smith's Lambda of Beckmann as Cycles approximates it (above):
    x = a2 tan^2 = a2 (1/cos^2 - 1); 0 where x < 0.39 (a >= 1.6), else
    ((0.396 a - 1.259) a + 1) / ((2.181 a + 3.535) a), a = 1 / sqrt(x).
    In the arrays' float type."""
    cos = np.asarray(cos)
    t2 = np.maximum(1.0 / np.maximum(cos * cos, 1e-30) - 1.0, 0.0)
    x = np.asarray(a2) * t2
    a = 1.0 / np.sqrt(np.maximum(x, 0.39))
    lam = ((0.396 * a - 1.259) * a + 1.0) / ((2.181 * a + 3.535) * a)
    return np.where(x < 0.39, 0.0, lam).astype(lam.dtype)


def d_beckmann(a2, cos_h):
    """Cycles' Beckmann D(h) of cos_h = n.h (cos^2 clamped to 1):
    D = exp(-tan^2 / a2) / (pi a2 cos^4), tan^2 = (1 - cos^2) / cos^2."""
    c2 = np.minimum(np.asarray(cos_h) ** 2, 1.0)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        d = np.exp(-(1.0 - c2) / (c2 * a2)) / (math.pi * a2 * c2 * c2)
    return np.where(c2 > 0, d, 0.0)


def beckmann_mg(a2, nh, s2, hh, cos_i, lam_o):
    """(R,) the Beckmann lobe's M / F (light cosine included) without the
    1 / (4 n.wo) factor: D(h) G2, from H = wi + wo unnormalised (nh = n.H,
    s2 = |n x H|^2, hh = |H|^2: tan^2 = s2 / nh^2, cos^4 = nh^4 / hh^2),

        D  = exp(-s2 / (a2 nh^2)) hh^2 / (pi a2 nh^4)
        G2 = 1 / (1 + Lambda(wo) + Lambda(wi))        (lambda_beckmann)

    cos_i > 0, nh > 0 (the caller masks the others); lam_o (R,) Lambda(wo)."""
    nh2 = nh * nh
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        d = np.exp(-s2 / (a2 * nh2)) * (hh * hh) / (np.float32(math.pi) * a2 * nh2 * nh2)
    g2 = 1 / (1 + lam_o + lambda_beckmann(a2, cos_i))
    return np.where(nh > 0, d * g2, 0).astype(np.float32)


def ashikhmin_shirley_exponent(a2):
    """Cycles' bsdf_ashikhmin_shirley_roughness_to_exponent(alpha) =
    2 / alpha^2 - 2 of a2 = alpha^2 (its set-up clamps alpha to [1e-4, 1],
    a2 to [1e-8, 1]; widened a2 above 1 give n = 0)."""
    return 2 / np.clip(a2, 1e-8, 1) - 2


def ashikhmin_shirley_mg(a2, sin2_h, c, cos_i, cos_o):
    """(R,) the Ashikhmin-Shirley lobe's M / F (light cosine included) as
    Cycles evaluates it, with its clamps (cos_i, cos_o >= 1e-6, wi.h >= 1e-6):

        n    = 2 / a2 - 2,   norm = (n + 1) / (8 pi)
        pump = 1 / max(1e-6, (wi.h) max(cos_i, cos_o))
        M    = cos_i norm (n.h)^n pump

    0 where cos_i <= 0, cos_o <= 0 or a2 <= 1e-8 (alpha <= 1e-4: Cycles'
    singular lobe). sin2_h = sin^2(n, h), c = wi.h (R,): (n.h)^n =
    exp(n/2 log(1 - sin^2)), exact near the peak where n reaches 10^5 (a
    power of a float32 cosine would be off by percents there)."""
    n = ashikhmin_shirley_exponent(a2)
    ci = np.maximum(cos_i, 1e-6)
    co = np.maximum(cos_o, 1e-6)
    hi = np.maximum(np.abs(c), 1e-6)
    pump = 1 / np.maximum(hi * np.maximum(ci, co), 1e-6)
    with np.errstate(divide="ignore", under="ignore"):
        lobe = np.exp(0.5 * n * np.log1p(-np.clip(sin2_h, 0, 1)))
    m = ci * (n + 1) * np.float32(1 / (8 * math.pi)) * lobe * pump
    return np.where((cos_i > 0) & (cos_o > 0) & (a2 > 1e-8), m, 0).astype(np.float32)


def sample_ashikhmin_shirley(a2, u1, u2):
    """(R,3) float64 half vectors of density (n + 1) / (2 pi) cos^n(theta_h)
    (Cycles' isotropic Ashikhmin-Shirley sampling): cos theta = u2^(1 / (n +
    1)), phi = 2 pi u1."""
    n = ashikhmin_shirley_exponent(np.asarray(a2, np.float64))
    ch = np.power(np.asarray(u2, np.float64), 1 / (n + 1))
    sh = np.sqrt(np.clip(1 - ch * ch, 0, 1))
    phi = 2 * math.pi * np.asarray(u1, np.float64)
    return np.stack([sh * np.cos(phi), sh * np.sin(phi), ch], axis=1)


def sample_lobe(wo_local, a2, dist, u1, u2):
    """(R,3) float64 half vectors of R lobes of distribution codes dist (R,)
    seen from wo_local (R,3): GGX and Beckmann by their visible normals
    (sample_vndf, sample_beckmann_vndf, as Cycles), Ashikhmin-Shirley as
    Cycles (sample_ashikhmin_shirley); lobe_reflection_weight gives each its
    weight."""
    a2 = np.asarray(a2, np.float64)
    dist = np.asarray(dist)
    u1, u2 = np.asarray(u1, np.float64), np.asarray(u2, np.float64)
    if not dist.any():
        return sample_vndf(wo_local, np.sqrt(a2), u1, u2)
    h = np.empty((a2.shape[0], 3))
    wo_local = np.asarray(wo_local)
    for code, fn in ((DIST_GGX, sample_vndf), (DIST_BECKMANN, sample_beckmann_vndf)):
        r = np.flatnonzero(dist == code)
        if r.size:
            h[r] = fn(wo_local[r], np.sqrt(a2[r]), u1[r], u2[r])
    r = np.flatnonzero(dist == DIST_ASHIKHMIN_SHIRLEY)
    if r.size:
        h[r] = sample_ashikhmin_shirley(a2[r], u1[r], u2[r])
    return h


def lobe_reflection_weight(a2, dist, cos_o, cos_i, c, cos_h, f):
    """(R,3) the weight f cos_i / pdf of a reflection sampled by sample_lobe
    (c = wo.h = wi.h, cos_h = n.h; 0 where cos_i <= 0 or c <= 0):

        GGX               F G2 / G1(wo)                      (reflection_weight)
        Beckmann          F G2 (1 + Lambda_exact(wo))        (the visible normals' density is
                          G1_exact(wo) (wo.h) D / n.wo; G2 with Cycles' approximate Lambda)
        Ashikhmin-Shirley F cos_i / max(cos_i, cos_o)        (Cycles' eval / pdf = cos_i pump wi.h)

    f (R,3) the Fresnel factor F(wi.h)."""
    a2 = np.asarray(a2, np.float64)
    dist = np.asarray(dist)
    cos_o, cos_i, c, cos_h = (np.asarray(x, np.float64) for x in (cos_o, cos_i, c, cos_h))
    w = reflection_weight(a2, cos_o, cos_i, f)
    if not dist.any():
        return w
    ok = (cos_i > 0) & (c > 0)
    b = np.flatnonzero(dist == DIST_BECKMANN)
    if b.size:
        co = np.maximum(cos_o[b], 1e-7)
        g2 = 1 / (1 + lambda_beckmann(a2[b], co) + lambda_beckmann(a2[b], np.where(ok[b], cos_i[b], 1.0)))
        s = np.where(ok[b], g2 * (1 + lambda_beckmann_exact(a2[b], co)), 0.0)
        w[b] = np.asarray(f, np.float64)[b] * s[:, None]
    s_ = np.flatnonzero(dist == DIST_ASHIKHMIN_SHIRLEY)
    if s_.size:
        ci, co, hi = (np.maximum(x[s_], 1e-6) for x in (cos_i, cos_o, np.abs(c)))
        # eval / pdf = cos_i pump (wi.h), pump = 1 / max(1e-6, (wi.h) max(cos_i, cos_o))
        s = np.where(ok[s_], ci * hi / np.maximum(hi * np.maximum(ci, co), 1e-6), 0.0)
        w[s_] = np.asarray(f, np.float64)[s_] * s[:, None]
    return w


def lobe_reflection_pdf(a2, dist, cos_o, cos_h, c):
    """(R,) float64 Cycles' pdf of a reflection direction of each lobe (its
    eval's pdf, the MIS and Filter Glossy value, whatever sample_lobe draws
    with): GGX reflection_pdf; Beckmann its visible normals' G1(wo) D(h) /
    (4 n.wo) (Cycles samples Beckmann's VNDF); Ashikhmin-Shirley norm
    (n.h)^n / max(wi.h, 1e-6), norm = (n + 1) / (8 pi). c = wi.h."""
    a2 = np.asarray(a2, np.float64)
    dist = np.asarray(dist)
    cos_o, cos_h, c = (np.asarray(x, np.float64) for x in (cos_o, cos_h, c))
    pdf = reflection_pdf(a2, cos_o, cos_h)
    if not dist.any():
        return pdf
    b = np.flatnonzero(dist == DIST_BECKMANN)
    if b.size:
        co = np.maximum(cos_o[b], 1e-7)
        d = np.where(cos_h[b] > 0, d_beckmann(a2[b], cos_h[b]), 0.0)
        pdf[b] = d / (4.0 * co * (1.0 + lambda_beckmann(a2[b], co)))
    s = np.flatnonzero(dist == DIST_ASHIKHMIN_SHIRLEY)
    if s.size:
        n = ashikhmin_shirley_exponent(a2[s])
        lobe = np.power(np.maximum(cos_h[s], 1e-6), n)
        pdf[s] = (n + 1) / (8 * math.pi) * lobe / np.maximum(np.abs(c[s]), 1e-6)
    return pdf


# ---------------------------------------------------------------------------
# Beckmann's visible normals (the glossy rays of a Beckmann lobe)
# ---------------------------------------------------------------------------
def _erfc(x):
    """erfc(x) of float64 arrays: Numerical Recipes' Chebyshev fit (Press et
    al. 2007, erfcc: fractional error < 1.2e-7 everywhere)."""
    x = np.asarray(x, np.float64)
    z = np.abs(x)
    t = 1 / (1 + 0.5 * z)
    poly = -0.82215223 + t * 0.17087277
    for c in (1.48851587, -1.13520398, 0.27886807, -0.18628806, 0.09678418, 0.37409196, 1.00002368, -1.26551223):
        poly = c + t * poly
    with np.errstate(under="ignore"):
        r = t * np.exp(-z * z + poly)
    return np.where(x >= 0, r, 2 - r)


def _erfinv(y):
    """erfinv(y) of float64 arrays in (-1, 1): Giles 2010's approximation
    refined by two Newton steps on erfc (|y| clamped below 1 - 1e-15)."""
    y = np.clip(np.asarray(y, np.float64), -1 + 1e-15, 1 - 1e-15)
    w = -np.log((1 - y) * (1 + y))
    wa = w - 2.5
    pa = 2.81022636e-08
    for c in (3.43273939e-07, -3.5233877e-06, -4.39150654e-06, 0.00021858087, -0.00125372503, -0.00417768164,
              0.246640727, 1.50140941):
        pa = c + pa * wa
    wb = np.sqrt(w) - 3
    pb = -0.000200214257
    for c in (0.000100950558, 0.00134934322, -0.00367342844, 0.00573950773, -0.0076224613, 0.00943887047,
              1.00167406, 2.83297682):
        pb = c + pb * wb
    x = np.abs(np.where(w < 5, pa, pb) * y)
    q = 1 - np.abs(y)                                  # erfc(x) = 1 - |y|
    for _ in range(2):
        # x -= (erf(x) - |y|) / erf'(x) = ((1 - |y|) - erfc(x)) / (2 / sqrt(pi) exp(-x^2))
        with np.errstate(over="ignore"):
            x = x - (q - _erfc(x)) * (0.5 * math.sqrt(math.pi)) * np.exp(x * x)
    return np.copysign(x, y)


def lambda_beckmann_exact(a2, cos):
    """Smith's Lambda of Beckmann, exact (Heitz 2014 eq. 72): with a =
    cos / (alpha sin), Lambda = (exp(-a^2) / (a sqrt(pi)) - erfc(a)) / 2;
    the normalisation of the visible normals sample_beckmann_vndf draws."""
    cos = np.clip(np.asarray(cos, np.float64), 1e-7, 1.0)
    sin = np.sqrt(np.maximum(1 - cos * cos, 1e-30))
    a = cos / (np.sqrt(np.asarray(a2, np.float64)) * sin)
    with np.errstate(under="ignore"):
        lam = 0.5 * (np.exp(-a * a) / (a * math.sqrt(math.pi)) - _erfc(a))
    return np.maximum(lam, 0.0)


def sample_beckmann_vndf(wo_local, alpha, u1, u2):
    """(R,3) float64 half vectors (local frame, z the normal) distributed as
    the visible normals of an isotropic Beckmann lobe of width alpha (R,)
    seen from wo_local (R,3), from uniform u1, u2 (R,) in [0, 1): Heitz &
    d'Eon 2014's stretched sampling with Jakob 2014's slope inversion, as
    Cycles' microfacet_beckmann_sample_vndf (its Newton steps with a
    bisection fallback, here in float64 to 1e-12):

        v = normalise(alpha wo_x, alpha wo_y, wo_z), theta its angle, K = tan theta / sqrt(pi)
        slope_x: the root b of 1 + b + K exp(-erfinv(b)^2) = u1 (1 + erf(cot theta) + K exp(-cot^2 theta))
                 on [-1, erf(cot theta)], slope_x = erfinv(b); slope_y = erfinv(2 u2 - 1)
        (normal incidence: r = sqrt(-log(1 - u1)), phi = 2 pi u2)
        h = normalise(-alpha (R_phi slope)_x, -alpha (R_phi slope)_y, 1)"""
    al = np.asarray(alpha, np.float64)
    u1, u2 = np.asarray(u1, np.float64), np.asarray(u2, np.float64)
    v = np.asarray(wo_local, np.float64) * np.stack([al, al, np.ones_like(al)], axis=1)
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-30)
    cos_t = np.clip(v[:, 2], 1e-7, 1.0)
    sin_t = np.sqrt(np.maximum(1 - cos_t * cos_t, 0.0))
    flat = sin_t > 1e-7
    cos_p = np.where(flat, v[:, 0] / np.where(flat, sin_t, 1), 1.0)
    sin_p = np.where(flat, v[:, 1] / np.where(flat, sin_t, 1), 0.0)
    tan_t = sin_t / cos_t
    cot_t = cos_t / np.maximum(sin_t, 1e-30)
    erf_a = 1 - _erfc(cot_t)
    with np.errstate(under="ignore"):
        exp_a2 = np.exp(-cot_t * cot_t)
    k = tan_t / math.sqrt(math.pi)
    y_approx = u1 * (1 + erf_a + k * (1 - erf_a * erf_a))
    y_exact = u1 * (1 + erf_a + k * exp_a2)
    with np.errstate(invalid="ignore", divide="ignore"):
        b = np.where(k > 0, (0.5 - np.sqrt(np.maximum(k * (k - y_approx + 1) + 0.25, 0))) / np.where(k > 0, k, 1),
                     y_approx - 1)
    lo, hi = np.full(b.shape, -1.0), erf_a.copy()
    b = np.clip(b, lo, hi)
    for _ in range(16):
        x = _erfinv(b)
        f = 1 + b + k * np.exp(-x * x) - y_exact               # increasing in b on [-1, erf(cot)]
        lo = np.where(f < 0, b, lo)
        hi = np.where(f >= 0, b, hi)
        step = b - f / np.maximum(1 - x * tan_t, 1e-12)        # df/db = 1 - x tan theta
        b = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
    sx = _erfinv(b)
    sy = _erfinv(2 * u2 - 1)
    head_on = cos_t >= 0.99999
    r = np.sqrt(-np.log1p(-u1))
    phi = 2 * math.pi * u2
    sx = np.where(head_on, r * np.cos(phi), sx)
    sy = np.where(head_on, r * np.sin(phi), sy)
    cos_p = np.where(head_on, 1.0, cos_p)
    sin_p = np.where(head_on, 0.0, sin_p)
    rx = cos_p * sx - sin_p * sy
    ry = sin_p * sx + cos_p * sy
    h = np.stack([-al * rx, -al * ry, np.ones_like(al)], axis=1)
    return h / np.linalg.norm(h, axis=1, keepdims=True)
