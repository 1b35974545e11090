"""Upper bounds of M*G over every light of a light-tree node.

Walter et al. 2005, sec. 4.1 (error bounds): the error of a cluster C is
bounded by  M_ub * G_ub * V_ub * I_C  with V_ub = 1. This module returns
M_ub * G_ub per colour channel, vectorised over R (shading point, node)
pairs; the caller gathers the node arrays of the pairs and forms the error
bound ``luminance(bound * node_intensity)``.

Geometric term (sec. 4.1, "Geometric term"): d_min = distance from x to the
node's bounding box; x inside (or on) the box -> the bound is infinite.
    omni         G_ub = spot_ub / d_min^2   (spot_ub <= 1 from the node's
                 cone of spot axes, _spot_factor_ub; 1 without one)
    oriented     G_ub = cos_ub(emitter) / d_min^2
    directional  G_ub = 1

Cosines over a box, "the box trick" (Walter et al. 2005, sec. 4.1,
"Material term"): transform the box into a frame whose z axis is
the axis of interest, take the bounding box [m, M] of the transformed box;
if M_z <= 0 every cosine is <= 0, else

    cos_ub = M_z / sqrt(mx^2 + my^2 + M_z^2),
    mx^2 = 0 if m_x <= 0 <= M_x else min(m_x^2, M_x^2)   (same for y).

The bounding box of a rotated axis-aligned box is computed exactly by
interval arithmetic (centre c, half extent h: the projection on a unit axis a
is [c.a - h.|a|, c.a + h.|a|]), which equals the bounding box of the eight
transformed corners.

Floating point: every bound must hold for the float32 values eval_mg
computes. The box of vectors p - x is formed as [bbox_min - x, bbox_max - x]
in float32; rounding is monotone, so eval_mg's float32 p - x lies exactly in
it. The remaining roundings (projections, square roots, powers) are covered by
(1) inflating the rotated box by an absolute margin of 4e-6 * |box|_1,
(2) inflating the glossy-lobe cosine by (1 + 1e-6) before raising it to n,
(3) widening cone half-angles by 1e-6 radians (the stored float32 cosine
    is itself rounded towards -1) and adding 1e-6 to the emitter cosine
    bound, and
(4) multiplying the final bound by (1 + 1e-4).
A bound is exactly 0 only when the inflated quantities are still <= 0, i.e.
when every light of the node certainly contributes 0.

Implementation (speed; the arithmetic is the one above): everything is column
arithmetic on (R,) float32 arrays, in chunks of CHUNK pairs so that the
temporaries stay in cache. The box is kept doubled, c2 = lo + hi = 2c and
s = lo - hi = -2h (and the margin doubled): scaling by 2 is exact in binary
floating point, so every projection is exactly twice the one above and the
cosines (ratios) are unchanged; max(lo, -hi) of a projection is computed as
|c.a| - h.|a| (exact: the same rounded operation). The geometric gap uses lo
and -hi = x - bbox_max themselves (exact negation of bbox_max - x).
``error_bound`` fuses the per-channel bound with the caller's error
``luminance(bound * node_intensity)`` through a NodeTable (node boxes, the
intensity pre-weighted by LUMINANCE / pi, the frame of the normal cone), so
that the error of a pair costs a few scalar products.
"""


from __future__ import annotations

import numpy as np

from .scene import LIGHT_KINDS
from .shading import (INV_2PI, INV_PI, LUMINANCE, ShadingPoints, ggx_columns, ggx_terms,
                      orthonormal_basis, powf, scale_rows)

# float32 safety factors (see the module docstring)
BOX_MARGIN = np.float32(4e-6)      # absolute, times the box's L1 extent |c| + h
LOBE_INFLATE = np.float32(1 + 1e-6)
CONE_ANGLE_WIDEN = 1e-6            # radians, float64 (see _cone_frames)
EMITTER_COS_EPS = np.float32(1e-6)
BOUND_INFLATE = np.float32(1 + 1e-4)

CHUNK = 16384                       # pairs per pass (temporaries of 64 kB)
_TINY = np.float32(1e-45)           # smallest float32 subnormal: max(den, _TINY) == den if den > 0
_F32 = np.float32


# ---------------------------------------------------------------------------
# column kernels: lists of (r,) float32 arrays


def _box(bmin, bmax, x):
    """The box of vectors p - x for p in [bmin, bmax] (each (r,3), x None =
    the origin): lo = bmin - x, nhi = x - bmax = -hi (lists of 3 columns;
    None for x None), c2 = lo + hi, s = lo - hi (= 2c, -2h) and
    m2 = 2 * margin."""
    if x is None:
        # (directional: no geometric term, lo and -hi are not needed)
        lo = nhi = None
        c2 = [np.add(bmin[:, k], bmax[:, k]) for k in range(3)]
        s = [np.subtract(bmin[:, k], bmax[:, k]) for k in range(3)]
    else:
        lo = [np.subtract(bmin[:, k], x[:, k]) for k in range(3)]
        nhi = [np.subtract(x[:, k], bmax[:, k]) for k in range(3)]
        c2 = [np.subtract(lo[k], nhi[k]) for k in range(3)]
        s = [np.add(lo[k], nhi[k]) for k in range(3)]
    # m2 = BOX_MARGIN * sum_k (|c2_k| - s_k)
    m2 = np.abs(c2[0])
    m2 -= s[0]
    t = np.abs(c2[1])
    t -= s[1]
    m2 += t
    np.abs(c2[2], out=t)
    t -= s[2]
    m2 += t
    m2 *= BOX_MARGIN
    return lo, nhi, c2, s, m2


def _doubled_box(c, h, margin):
    """The doubled box columns (c2, s, m2) of _box from the box of vectors
    p - x given by its centre c and half extents h (each (r,3)) and its
    margin (r,) (emitter_cos_ub_framed, spot_factor_ub_box)."""
    c = np.asarray(c, np.float32)
    h = np.asarray(h, np.float32)
    c2 = [c[:, k] * 2 for k in range(3)]      # c2 = 2c
    s = [h[:, k] * -2 for k in range(3)]      # s = -2h
    m2 = np.asarray(margin, np.float32) * 2   # m2 = 2 margin
    return c2, s, m2


def _proj(a, c2, s, m2):
    """Projection of the doubled box on the unit axis a (3 columns):
    (c2.a, 2 (h.|a| + margin)), each (r,)."""
    pc = a[0] * c2[0]
    t = a[1] * c2[1]
    pc += t
    np.multiply(a[2], c2[2], out=t)
    pc += t
    q = np.abs(a[0])
    q *= s[0]
    np.abs(a[1], out=t)
    t *= s[1]
    q += t
    np.abs(a[2], out=t)
    t *= s[2]
    q += t
    np.subtract(m2, q, out=q)          # s <= 0: m2 - q = 2 (margin + h.|a|)
    return pc, q


def _gap(pc, ph):
    """max(0, lo, -hi) of the projection [pc - ph, pc + ph] (in place)."""
    np.abs(pc, out=pc)
    pc -= ph
    np.maximum(pc, 0, out=pc)
    return pc


def _cos_ub_cols(frame, c2, s, m2):
    """Box trick, clamped: max(0, max cos(angle to z)) over the box in the
    frame (3 axes of 3 columns: t, b, z) -> (r,) float32 in [0, 1]."""
    gx = _gap(*_proj(frame[0], c2, s, m2))
    gy = _gap(*_proj(frame[1], c2, s, m2))
    pz, hz = _proj(frame[2], c2, s, m2)
    pz += hz                            # M_z
    np.maximum(pz, 0, out=pz)
    den = np.multiply(gx, gx, out=gx)
    gy *= gy
    den += gy
    np.multiply(pz, pz, out=gy)
    den += gy
    np.sqrt(den, out=den)
    np.maximum(den, _TINY, out=den)     # den == 0 only if M_z == 0: 0 / tiny = 0
    return np.divide(pz, den, out=den)


def _emitter_cos_cols(cone_frame, cos_b, sin_b, c2, s, m2):
    """Upper bound (r,) of max(0, dot(n_l, (x - p)/|x - p|)) over the box and
    the cone (see emitter_cos_ub); the box {x - p} has centre -c: the
    projections negate, the half extents do not."""
    px, hx = _proj(cone_frame[0], c2, s, m2)
    py, hy = _proj(cone_frame[1], c2, s, m2)
    pz, hz = _proj(cone_frame[2], c2, s, m2)
    mz = np.subtract(hz, pz, out=hz)    # M_z of {x - p} = -pz + hz
    below = mz <= 0
    # M_z > 0: the nearest vector has the smallest |x|, |y| (max(0, lo, -hi));
    # M_z <= 0: cos = z/|v| is largest with the largest |x|, |y| (|c| + h)
    r2 = None
    for p, h in ((px, hx), (py, hy)):
        np.abs(p, out=p)
        far = p + h
        far *= below
        p -= h
        np.maximum(p, far, out=p)       # far = 0 above (-> max(0, ...)), >= 0 below
        p *= p
        if r2 is None:
            r2 = p
        else:
            r2 += p
    length = mz * mz
    length += r2
    np.sqrt(length, out=length)
    zero = length <= 0
    any_zero = bool(zero.any())
    if any_zero:
        length[zero] = 1
    cos_t = np.divide(mz, length, out=mz)
    np.sqrt(r2, out=r2)
    sin_t = np.divide(r2, length, out=r2)
    cos_ub = np.multiply(cos_t, cos_b, out=length)
    sin_t *= sin_b
    cos_ub += sin_t
    cos_ub += EMITTER_COS_EPS
    inside_cone = cos_t >= cos_b        # theta_min <= b (incl. whole sphere)
    if any_zero:
        inside_cone |= zero
    np.maximum(cos_ub, inside_cone, out=cos_ub)
    np.minimum(cos_ub, 1, out=cos_ub)
    np.maximum(cos_ub, 0, out=cos_ub)
    return cos_ub


def _geometric(lo, nhi, min_d2=0.0):
    """(G_ub = BOUND_INFLATE / max(d_min^2, min_d2), inside) from the box of
    p - x: per axis gap max(lo, -hi, 0); inf inside the box unless min_d2 > 0
    (clamped VPLs: G = cos / max(d^2, d_clamp^2) <= 1 / d_clamp^2)."""
    d2 = None
    for k in range(3):
        gap = np.maximum(lo[k], nhi[k])
        np.maximum(gap, 0, out=gap)
        gap *= gap
        if d2 is None:
            d2 = gap
        else:
            d2 += gap
    if min_d2 > 0:
        np.maximum(d2, np.float32(min_d2), out=d2)
    inside = d2 <= 0
    with np.errstate(divide="ignore"):
        g = np.divide(BOUND_INFLATE, d2, out=d2)
    return g, inside


def _frame_cols(frame):
    """(r,3,3) rows t, b, z -> 3 axes of 3 column views."""
    return [[frame[:, a, k] for k in range(3)] for a in range(3)]


def _cone_frames(cone_axis, cone_cos):
    """Per pair or per node: (t, b, axis) frames (r,3,3), cos_b, sin_b (r,) of
    the widened cone.

    cone_cos is a float32 cosine rounded towards -1 (the light tree's
    cones, lighttree._cone_cos_float32, are). The half-angle is widened by
    CONE_ANGLE_WIDEN radians in float64, for the float32 axis and frame:
    widening the cosine instead (cos_b - eps) would widen a cone of one
    normal (cos_b = 1) to sqrt(2 eps) radians, so that emitters seen edge-on
    from a point just behind them (a ceiling above downward fixtures) kept a
    bound > 0 and refined to max_cut."""
    frame = np.empty((cone_axis.shape[0], 3, 3), np.float32)
    frame[:, 2] = cone_axis
    frame[:, 0], frame[:, 1] = orthonormal_basis(frame[:, 2])
    half = np.arccos(np.clip(np.asarray(cone_cos, np.float64), -1, 1)) + CONE_ANGLE_WIDEN
    half = np.minimum(half, np.pi)
    return frame, np.cos(half).astype(np.float32), np.sin(half).astype(np.float32)


def _pick(a, sel):
    """Rows sel (index array or slice) of a."""
    return a[sel] if isinstance(sel, slice) else np.take(a, sel, axis=0)


# GGX lobes (shading.ggx_mg): the half vector's sin^2 bound is shrunk by a
# relative GGX_S2_REL and an absolute GGX_S2_ABS (float32 rounding of the
# directions, of 1 - cos, and of the mirror direction; see ggx_d_bound).
GGX_S2_REL = np.float32(1 - 1e-3)
GGX_S2_ABS = np.float32(1e-6)


def ggx_d_bound(cos_lobe_ub, a2_lo, a2_hi=None):
    """Upper bound (r,) of the GGX distribution D(h) over lights whose
    direction wi has cos(wi, r) <= cos_lobe_ub (r the mirror of wo about n),
    for a2 in [a2_lo, a2_hi] (a2_hi None: a2_lo).

    The half vector h of wi and wo and the normal n (the half vector of r and
    wo) make an angle of at least half the angle between wi and r: with R_x
    the half turn about x, wi = R_h wo and r = R_n wo, and R_h R_n is a
    rotation by twice the angle (h, n), which moves wo by at most that much.
    So sin^2(n, h) >= sin^2(theta/2) = (1 - cos_lobe_ub) / 2, and D =
    a2 / (pi (a2 + (1 - a2) sin^2)^2) decreases in sin^2. Over a2 in [lo, hi]
    D is largest at a2 = sin^2 / cos^2 clamped to the range."""
    s2 = np.float32(0.5) * (1 - np.minimum(cos_lobe_ub, 1))
    s2 *= GGX_S2_REL
    s2 -= GGX_S2_ABS
    np.maximum(s2, 0, out=s2)
    u = a2_lo
    if a2_hi is not None:
        u = np.clip(s2 / np.maximum(1 - s2, np.float32(1e-30)), a2_lo, a2_hi)
    den = u + (1 - u) * s2
    # Rows without a GGX lobe (a2 = 0) at s2 = 0 give 0 / 0; the callers zero
    # those rows (bounds._glossy_lobe: d[~gsel] = 0; blockcuts: GGX rows only,
    # a2 > 0), so the NaN is never a bound: no warning for it.
    with np.errstate(invalid="ignore", divide="ignore"):
        return u / (np.float32(np.pi) * den * den)


def _half_vector_s2(cos_lobe_ub):
    """ggx_d_bound's lower bound (r,) float32 of sin^2(n, h), shrunk."""
    s2 = np.float32(0.5) * (1 - np.minimum(cos_lobe_ub, 1))
    s2 *= GGX_S2_REL
    s2 -= GGX_S2_ABS
    return np.maximum(s2, 0, out=s2)


def beckmann_d_bound(cos_lobe_ub, a2_lo, a2_hi=None):
    """Upper bound (r,) float32 of Cycles' Beckmann D(h) (microfacet.d_beckmann)
    over lights whose direction wi has cos(wi, r) <= cos_lobe_ub, for a2 in
    [a2_lo, a2_hi] (None: a2_lo).

    As in ggx_d_bound, tan^2(n, h) >= t = s2 / (1 - s2), s2 = (1 -
    cos_lobe_ub) / 2 (shrunk). With 1 / cos^4 = (1 + tan^2)^2,
    D = exp(-tan^2 / a) (1 + tan^2)^2 / (pi a) is not monotone: in tan^2 it
    rises up to 2a - 1 and falls after (d/dt log D = 2 / (1 + t) - 1 / a), so
    over tan^2 >= t its max is at T(a) = max(t, 2a - 1) (a > 1/2: the peak is
    off the normal). g(a) = D(T(a), a) rises up to a = t and falls after
    while 2a - 1 <= t, and is 4 a exp(1/a - 2) / pi beyond a = (1 + t) / 2
    (falling below a = 1, rising above): its max over [a2_lo, a2_hi] is at
    one of a2_lo, a2_hi, t or (1 + t) / 2 clamped to the range. Evaluated
    in float64, rounded up by 1e-5 and 1e-30 (eval_mg's float32 exp, its
    denormals where the tail underflows; t is already shrunk)."""
    s2 = _half_vector_s2(cos_lobe_ub).astype(np.float64)
    t = s2 / np.maximum(1 - s2, 1e-30)
    lo = np.asarray(a2_lo, np.float64)
    hi = lo if a2_hi is None else np.asarray(a2_hi, np.float64)
    best = np.zeros(t.shape)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        for a in (lo, hi, np.clip(t, lo, hi), np.clip((1 + t) * 0.5, lo, hi)):
            tt = np.maximum(t, 2 * a - 1)
            d = np.exp(-tt / a) * (1 + tt) * (1 + tt) / (np.pi * a)
            best = np.fmax(best, d)
    return (best * (1 + 1e-5) + 1e-30).astype(np.float32)


def ashikhmin_shirley_d_bound(cos_lobe_ub, cos_back_ub, a2_lo, a2_hi=None):
    """Upper bound (r,) float32 of an Ashikhmin-Shirley lobe's M / F
    (microfacet.ashikhmin_shirley_mg, light cosine included) over lights
    whose direction wi has cos(wi, r) <= cos_lobe_ub and cos(-wo, wi) <=
    cos_back_ub, for a2 in [a2_lo, a2_hi] (None: a2_lo).

    M / F = cos_i norm (n.h)^n pump <= norm (n.h)^n / max(wi.h, 1e-6): with
    pump = 1 / max(1e-6, (wi.h) m), m = max(cos_i, cos_o) >= cos_i, cos_i pump
    <= 1 / (wi.h) (also where the 1e-6 clamps, wi.h clamped >= 1e-6). Then
    (n.h)^2 <= 1 - s2 (ggx_d_bound's s2), wi.h >= c_lo (fresnel_interval,
    from cos_back_ub), and for n in [n(a2_hi), n(a2_lo)], n(a) = 2 / a - 2
    >= 0 (microfacet.ashikhmin_shirley_exponent):
        M / F <= (n_max + 1) / (8 pi) (1 - s2)^(n_min / 2) / max(c_lo, 1e-6)."""
    from .microfacet import ashikhmin_shirley_exponent
    s2 = _half_vector_s2(cos_lobe_ub)
    c_lo, _, _ = fresnel_interval(cos_back_ub)
    lo = np.asarray(a2_lo, np.float32)
    hi = lo if a2_hi is None else np.asarray(a2_hi, np.float32)
    n_max = ashikhmin_shirley_exponent(lo).astype(np.float32)
    n_min = ashikhmin_shirley_exponent(hi).astype(np.float32)
    lobe = np.exp(np.float32(0.5) * n_min * np.log1p(-s2))        # (1 - s2)^(n_min / 2)
    out = (n_max + 1) * np.float32(1 / (8 * np.pi)) * lobe / np.maximum(c_lo, np.float32(1e-6))
    return out * np.float32(1 + 1e-5)


def transmission_d_bound(a2_lo, a2_hi=None, peak=None):
    """Upper bound (r,) float32 of the D factor of a glass's transmission
    lobe, M <= F K D (dielectric.py, "The transmission lobe"; K
    dielectric.transmission_k), for a2 in [a2_lo, a2_hi] (None: a2_lo).

    peak None: GGX's peak D(n) = 1 / (pi a2) at the least a2 (widened
    lobes only raise a2), over every light direction, rounded up by 1e-5.
    peak = (cos_peak_ub, eta, cos_o) (r,) each: the lights' directions wi
    have cos(wi, t) <= cos_peak_ub about the smooth refraction direction t
    of the view (the lobe's peak), eta and cos_o = n.wo > 0 the rows' (view
    side); then sin^2(n, h) >= sin^2(transmission_half_angle_lb) and
    ggx_d_bound of that angle bounds D."""
    if peak is None:
        a2 = np.maximum(np.asarray(a2_lo, np.float32), np.float32(1e-12))
        return np.float32(1 + 1e-5) / (np.float32(np.pi) * a2)
    return ggx_d_bound(_peak_cos(*peak), a2_lo, a2_hi)


def beckmann_transmission_d_bound(a2_lo, a2_hi=None, peak=None):
    """transmission_d_bound of a Beckmann glass's transmission lobe: the
    largest Beckmann D over every half vector (beckmann_d_bound of no
    angle to the peak) for a2 in [a2_lo, a2_hi]; with peak (as there),
    beckmann_d_bound of transmission_half_angle_lb."""
    if peak is None:
        return beckmann_d_bound(np.ones(np.shape(a2_lo), np.float32), a2_lo, a2_hi)
    return beckmann_d_bound(_peak_cos(*peak), a2_lo, a2_hi)


def _refraction_stretch(c, k):
    """(r,) L(c) = |c / sqrt(c^2 - k) - 1| (transmission_half_angle_lb), inf
    where c^2 <= k (total internal reflection)."""
    q = c * c - k
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(q > 0, np.abs(c / np.sqrt(np.maximum(q, 1e-300)) - 1), np.inf)


def transmission_half_angle_lb(cos_peak_ub, eta, cos_o) -> np.ndarray:
    """(r,) float64 phi_lo <= pi / 2: every microfacet normal h through which
    the view wo refracts into a light direction wi with cos(wi, t) <=
    cos_peak_ub (t the refraction of wo through n, the lobe's peak) has
    angle(h, n) > phi_lo (0 where t does not exist: total internal
    reflection at n); eta (r,) the relative index, cos_o = n.wo (r,).

    The refraction wi(h) of wo through h (dielectric.refract) moves with h
    by at most L(c) = |c / sqrt(c^2 - k) - 1| (angle per angle), c = wo.h,
    k = 1 - eta^2: in the plane of wo and h it turns by (1 - cos_o' /
    (eta cos_t')) per turn of h (Snell's law about h; eta cos_t' =
    sqrt(c^2 - k)), across it by |H'| / eta = |c - sqrt(c^2 - k)| / eta,
    no more. L decreases in c; eta > 1: L < 1. Along the arc from n to an
    h at angle phi from n, c >= cos(theta_o + phi) (theta_o = angle(wo,
    n)), and the arc stays where wo refracts (c > sqrt(k), eta < 1; c > 0,
    eta > 1: a cap about wo, convex). So angle(wi, t) <= Theta(phi) = phi
    L(max(cos(theta_o + phi), 0)), increasing in phi. With theta =
    acos(cos_peak_ub) and L0 = L(cos theta_o) (at n): Theta(phi) >= phi
    L0, so Theta(phi) < theta needs phi < theta / L0, where L <= L1 =
    L(max(cos(theta_o + theta / L0), 0)); any phi < theta / L1 (<= theta /
    L0) has Theta(phi) <= phi L1 < theta. A pair at angle theta or more
    from t has Theta(angle(h, n)) >= theta: angle(h, n) >= phi_lo = theta
    / L1 (eta > 1: also >= theta, as L < 1), shrunk by 1e-4 relative."""
    eta = np.asarray(eta, np.float64)
    cos_o = np.clip(np.asarray(cos_o, np.float64), 0, 1)
    theta = np.arccos(np.clip(np.asarray(cos_peak_ub, np.float64), -1, 1))
    theta_o = np.arccos(cos_o)
    k = 1 - eta * eta
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        phi1 = np.minimum(theta / _refraction_stretch(cos_o, k), np.pi)          # theta / L0
        phi1 = np.where(np.isnan(phi1), 0, phi1)
        l1 = _refraction_stretch(np.maximum(np.cos(np.minimum(theta_o + phi1, np.pi)), 0), k)
        phi = np.where(l1 > 0, theta / l1, np.pi)
    phi = np.where(eta > 1, np.maximum(phi, theta), phi)
    phi = np.where(cos_o * cos_o > k, phi, 0)                                  # t exists
    return np.minimum(np.nan_to_num(phi, nan=0.0), 0.5 * np.pi) * (1 - 1e-4)


def _peak_cos(cos_peak_ub, eta, cos_o) -> np.ndarray:
    """(r,) float32 c with (1 - c) / 2 = sin^2(phi_lo) (phi_lo =
    transmission_half_angle_lb): c = cos(2 phi_lo), rounded up, the
    argument of ggx_d_bound / beckmann_d_bound (which take half the angle
    off their peak)."""
    phi = transmission_half_angle_lb(cos_peak_ub, eta, cos_o)
    return np.minimum(np.cos(2 * phi) + 1e-7, 1).astype(np.float32)


def distribution_d_bound(kinds, cos_lobe_ub, cos_back_ub, a2_lo, a2_hi=None, peak=None):
    """Upper bound (r,) float32 of the D factor of M <= F K D (shading.ggx_table's
    K) of every distribution whose bit 1 << microfacet.DIST_* is set in
    kinds (r,) int: ggx_d_bound, beckmann_d_bound, ashikhmin_shirley_d_bound
    (their max where several are set: a block's points). cos_back_ub (r,)
    is read for Ashikhmin-Shirley rows only. A glass's transmission lobe
    (DIST_GGX_TRANSMISSION, DIST_BECKMANN_TRANSMISSION) gets
    transmission_d_bound / beckmann_transmission_d_bound, with peak =
    (cos_peak_ub, eta, cos_o) (r,) each (read on those rows) their bound
    off the refraction peak, without it their peak."""
    from .microfacet import (DIST_ASHIKHMIN_SHIRLEY, DIST_BECKMANN, DIST_BECKMANN_TRANSMISSION, DIST_GGX,
                             DIST_GGX_TRANSMISSION)
    kinds = np.asarray(kinds).astype(np.int64)
    if not (kinds & ~(1 << DIST_GGX)).any():
        return ggx_d_bound(cos_lobe_ub, a2_lo, a2_hi)
    out = np.zeros(np.shape(cos_lobe_ub), np.float32)
    for code, fn in ((DIST_GGX, ggx_d_bound), (DIST_BECKMANN, beckmann_d_bound),
                     (DIST_ASHIKHMIN_SHIRLEY, None), (DIST_GGX_TRANSMISSION, transmission_d_bound),
                     (DIST_BECKMANN_TRANSMISSION, beckmann_transmission_d_bound)):
        r = np.flatnonzero(kinds & (1 << code))
        if r.size == 0:
            continue
        lo = np.take(a2_lo, r)
        hi = None if a2_hi is None else np.take(a2_hi, r)
        if fn is transmission_d_bound or fn is beckmann_transmission_d_bound:
            d = fn(lo, hi, None if peak is None else tuple(np.take(v, r) for v in peak))
        elif fn is None:
            d = ashikhmin_shirley_d_bound(np.take(cos_lobe_ub, r), np.take(cos_back_ub, r), lo, hi)
        else:
            d = fn(np.take(cos_lobe_ub, r), lo, hi)
        out[r] = np.fmax(out[r], d)
    return out


# The dielectric Fresnel F_d(c, eta) decreases in c on [0, 1] for eta in
# [1, GGX_FD_MONOTONE_ETA] (checked on a fine grid: it stops being monotone
# near eta 3.7, and below eta 0.26); outside that range ggx_fresnel_bound
# bounds F_d by 1.
GGX_FD_MONOTONE_ETA = np.float32(3.5)
_C82 = np.float32(1 / 7)               # argmax of c (1 - c)^6 on [0, 1]


def ggx_fresnel_bound(t, cos_back_ub, terms=(True, True, True)):
    """Upper bound (r,3) float32 of the Fresnel factor F(c) = A + B (1-c)^5
    + C F_d(c, eta) - E c (1-c)^6 (microfacet.fresnel) of GGX rows t (r,24)
    (shading.ggx_table; a view with contiguous columns is fastest) over
    lights whose direction wi has cos(-wo, wi) <= cos_back_ub (r,) (the box
    trick about -wo, clamped at 0). terms (has B, has C, has E): whether
    any row's B, C, E may be non-zero (shading.ggx_terms); a term that is 0
    in every row is skipped (+ 0 changes no value), and with none
    cos_back_ub is not read (may be None).

    c = wi.h with h the half vector of wi and wo is cos(angle(wo, wi) / 2)
    = sqrt((1 + wo.wi) / 2) >= c_lo = sqrt((1 - cos_back_ub) / 2). On
    [c_lo, 1] each term is bounded by itself: (1-c)^5 <= (1-c_lo)^5,
    F_d(c) <= F_d(c_lo) (decreasing in c for eta in [1,
    GGX_FD_MONOTONE_ETA], else F_d <= 1), c (1-c)^6 >= 0 and <= its value
    at max(c_lo, 1/7); positive coefficients at the term's max, negative
    ones at its min. c_lo^2 is shrunk like ggx_d_bound's sin^2 (relative
    GGX_S2_REL, absolute GGX_S2_ABS; >= 3e-5 below the float32 c eval_mg
    computes) and 1e-6 (|A| + |B| + |C| + |E|) is added for the float32
    sum's cancellation. The bound is <= A+ + B+ + C+ (the points'
    ``specular``) where E >= 0.

    Column by column (r,) (broadcasting s5[:, None] over (r,3) rows makes
    numpy loop over rows of 3), the same operations per element as
        out = a + max(b, 0) s5; out += max(cc, 0) fd; out += max(-e, 0) g6
        out += 1e-6 (|a| + |b| + |cc| + |e|); out = max(out, 0)."""
    has_b, has_c, has_e = terms
    if has_b or has_c or has_e:
        c_lo, s5, g6 = fresnel_interval(cos_back_ub)
    fd = fresnel_dielectric_ub(c_lo, t[:, 1]) if has_c else None
    out = np.empty((t.shape[0], 3), np.float32, order="F")
    tmp = np.empty(t.shape[0], np.float32)
    for k in range(3):
        a = t[:, 2 + k]
        o = out[:, k]
        m = np.abs(a)                                  # |a| + |b| + |cc| + |e|, zero terms skipped
        if has_b:
            b = t[:, 5 + k]
            np.maximum(b, 0, out=o)
            o *= s5
            o += a                                     # a + max(b, 0) s5
            np.abs(b, out=tmp)
            m += tmp
        else:
            o[:] = a
        if has_c:
            cc = t[:, 8 + k]
            np.maximum(cc, 0, out=tmp)
            tmp *= fd
            o += tmp                                   # + max(cc, 0) fd
            np.abs(cc, out=tmp)
            m += tmp
        if has_e:
            e = t[:, 11 + k]
            np.negative(e, out=tmp)
            np.maximum(tmp, 0, out=tmp)
            tmp *= g6
            o += tmp                                   # + max(-e, 0) g6
            np.abs(e, out=tmp)
            m += tmp
        m *= np.float32(1e-6)
        o += m
    return np.maximum(out, 0, out=out)


def fresnel_interval(cos_back_ub):
    """(c_lo, (1 - c_lo)^5, max of c (1-c)^6 over [c_lo, 1]), each (r,)
    float32, from cos_back_ub (r,) (see ggx_fresnel_bound)."""
    c_lo2 = np.float32(0.5) * (1 - np.minimum(cos_back_ub, 1))
    c_lo2 *= GGX_S2_REL
    c_lo2 -= GGX_S2_ABS
    np.maximum(c_lo2, 0, out=c_lo2)
    c_lo = np.sqrt(c_lo2)
    # (1 - c_lo)^5
    s = 1 - c_lo
    s5 = s * s
    s5 *= s5
    s5 *= s
    # c (1-c)^6 rises on [0, 1/7] and falls after: its max over [c_lo, 1]
    cm = np.maximum(c_lo, _C82)
    g6 = (1 - cm) ** 6 * cm
    return c_lo, s5, g6


def fresnel_dielectric_ub(c_lo, eta):
    """(r,) float32 >= F_d(c, eta) for c in [c_lo, 1]: F_d(c_lo, eta) for eta
    in [1, GGX_FD_MONOTONE_ETA] (where F_d decreases in c), else 1."""
    from .microfacet import fresnel_dielectric
    fd = fresnel_dielectric(c_lo.astype(np.float64), eta.astype(np.float64)).astype(np.float32)
    mono = (eta >= 1) & (eta <= GGX_FD_MONOTONE_ETA)
    return np.where(mono, np.minimum(fd * np.float32(1 + 1e-6), 1), np.float32(1))


def _glossy_lobe(points, rows, gi, c2, s, m2, widen=0.0):
    """Phong lobe bound (n+2)/(2pi) cos_lobe_ub^n for the glossy pairs gi
    (their points ``rows``) -> (lobe (rg,), ggx (rg,) or None) float32 (the
    specular albedo not applied): ``ggx`` the GGX rows' bound of M / rho_s
    (receiver cosine included; their ``lobe`` 0), None without GGX rows;
    then also ``spec`` (rg,3), the pairs' specular factor: rho_s, and for
    GGX rows their Fresnel bound over the node (ggx_fresnel_bound).
    widen > 0 (directional lights standing for up to a solid
    angle Omega_max, widen = WIDEN_SAMPLES Omega_max / (2 pi),
    shading.widened_exponent): every light's
    exponent n' lies in [n / (1 + n widen), n], and for c <= 1
    (n'+2)/(2pi) c^n' <= (n+2)/(2pi) c^(n / (1 + n widen))."""
    c2g = [np.take(v, gi) for v in c2]
    sg = [np.take(v, gi) for v in s]
    m2g = np.take(m2, gi)
    cos_lobe = _cos_ub_cols(_frame_cols(np.take(points.frame_mirror, rows, axis=0)), c2g, sg, m2g)
    cos_lobe *= LOBE_INFLATE
    np.minimum(cos_lobe, 1, out=cos_lobe)
    ggx = points.ggx_lobe
    gsel = None if ggx is None else np.take(ggx, rows)
    if gsel is not None and gsel.all():
        lobe = np.zeros(rows.shape[0], np.float32)     # (every row GGX: its Phong lobe is 0, below)
    else:
        n = np.take(points.exponent, rows)
        lobe = powf(cos_lobe, n / (1 + n * np.float32(widen)) if widen > 0 else n)
        n = n + 2
        n *= INV_2PI
        lobe *= n
    spec = np.take(points.specular, rows, axis=0)
    if gsel is None or not gsel.any():
        return lobe, None, spec
    # GGX rows: M <= F_ub D_ub / (4 n.wo (1 + Lambda(wo))), with G2 <= 1 / (1 +
    # Lambda(wo)) and F_ub = ggx_fresnel_bound over the node (from the box
    # trick about -wo); not multiplied by the receiver cosine (it is in D G2 already)
    cols, terms = ggx_columns(points), ggx_terms(points)
    a2 = np.take(cols[0], rows)
    a2_hi = a2 + np.float32(0.5 * widen) if widen > 0 else None
    gg = np.flatnonzero(gsel)
    rows_g = np.take(rows, gg)
    dist = np.take(cols[23], rows)
    cos_back = None
    if dist.any() or any(terms):
        # (the box trick about -wo: the Fresnel terms' and Ashikhmin-Shirley's c_lo)
        sel = [np.take(v, gg) for v in c2g], [np.take(v, gg) for v in sg], np.take(m2g, gg)
        cos_back = _cos_ub_cols(_frame_cols(np.take(points.frame_back, rows_g, axis=0)), *sel)
    if dist.any():
        # (Beckmann and Ashikhmin-Shirley rows: their D bound, distribution_d_bound;
        # transmission rows: theirs off the refraction peak, _transmission_peak)
        d = np.zeros(rows.shape[0], np.float32)
        d[gg] = distribution_d_bound(1 << np.take(dist, gg).astype(np.int64), np.take(cos_lobe, gg), cos_back,
                                     np.take(a2, gg), None if a2_hi is None else np.take(a2_hi, gg),
                                     _transmission_peak(points, rows_g, np.take(dist, gg), c2g, sg, m2g, gg))
    else:
        d = ggx_d_bound(cos_lobe, a2, a2_hi)
    d *= np.take(cols[16], rows)
    lobe[gsel] = 0
    d[~gsel] = 0
    # the GGX rows' ggx_table rows, columns contiguous (shading.ggx_columns)
    spec[gg] = ggx_fresnel_bound(np.take(cols, rows_g, axis=1).T, cos_back, terms)
    return lobe, d, spec


def transmission_peak_frames(points) -> tuple:
    """((P,3,3) float32 frames about the smooth refraction direction t of
    the view through the normal, the transmission lobes' peak; (P,) bool t
    exists) of the batch's transmission rows (dielectric.refract of wo
    through the view side's normal, ggx_table's wo, normal and eta; other
    rows: a frame about the normal, False), cached on the batch with its
    ggx_table."""
    from .microfacet import TRANSMISSION_DISTS
    from .shading import _frame, ggx_table
    t = ggx_table(points)
    cached = getattr(points, "_peak_t", None)
    if cached is not None and cached[0] is t:
        return cached[1]
    from .dielectric import refract
    n = t.shape[0]
    direction = np.array(t[:, 20:23], np.float64)
    ok = np.zeros(n, bool)
    r = np.flatnonzero(np.isin(t[:, 23], TRANSMISSION_DISTS) & (t[:, 16] > 0))
    if r.size:
        nv = -t[r, 20:23].astype(np.float64)                       # the view side's normal
        peak, good = refract(t[r, 17:20].astype(np.float64), nv, t[r, 1].astype(np.float64))
        direction[r] = np.where(good[:, None], peak, direction[r])
        ok[r] = good
    norm = np.linalg.norm(direction, axis=1, keepdims=True)
    direction = np.where(norm > 0, direction / np.maximum(norm, 1e-30), [0, 0, 1])
    out = (_frame(direction.astype(np.float32)), ok)
    points._peak_t = (t, out)
    return out


def _transmission_peak(points, rows_g, dist_g, c2g, sg, m2g, gg):
    """distribution_d_bound's peak argument (cos_peak_ub, eta, cos_o) (g,) for
    _glossy_lobe's GGX pairs gg (their points rows_g, distributions dist_g;
    c2g, sg, m2g the glossy pairs' box terms): the box trick about each
    transmission row's peak frame (transmission_peak_frames), 1 where the
    peak does not exist (no bound off it); None without transmission rows."""
    from .microfacet import TRANSMISSION_DISTS
    tr = np.flatnonzero(np.isin(dist_g, TRANSMISSION_DISTS))
    if tr.size == 0:
        return None
    frames, ok = transmission_peak_frames(points)
    pt = np.take(rows_g, tr)
    sel = np.take(gg, tr)
    cos_peak = np.ones(gg.shape[0], np.float32)
    c = _cos_ub_cols(_frame_cols(np.take(frames, pt, axis=0)), [np.take(v, sel) for v in c2g],
                     [np.take(v, sel) for v in sg], np.take(m2g, sel))
    c *= LOBE_INFLATE
    cos_peak[tr] = np.where(np.take(ok, pt), np.minimum(c, 1), 1)
    cols = ggx_columns(points)
    return cos_peak, np.take(cols[1], rows_g), np.take(cols[14], rows_g)


def _glossy_rows(points, sel, any_glossy):
    """(gi, rows): the pairs of the chunk whose point is glossy, and those
    points; None if there are none."""
    if not any_glossy:
        return None
    flags = _pick(points.glossy, sel)
    if not flags.any():
        return None
    gi = np.flatnonzero(flags)
    if isinstance(sel, slice):
        rows = gi + sel.start
    else:
        rows = np.take(sel, gi)
    return gi, rows


# ---------------------------------------------------------------------------
# public API


def emitter_cos_ub(c: np.ndarray, h: np.ndarray, margin: np.ndarray,
                   cone_axis: np.ndarray, cone_cos: np.ndarray) -> np.ndarray:
    """Upper bound (R,) of max(0, dot(n_l, (x - p)/|x - p|)) over p in the box
    of vectors p - x (centre c, half h, each (R,3)) and unit normals n_l in
    the cone (cone_axis (R,3), cone_cos (R,) = cos b as float32 rounded
    towards -1, <= -1 whole sphere).

    Walter et al. 2005, sec. 4.1 (oriented lights): the box trick about the
    cone axis on the box {x - p} gives theta_min; then cos_ub = 1 if
    theta_min <= b, else cos(theta_min - b) = cos t cos b + sin t sin b
    (triangle inequality on the sphere), computed without acos.
    """
    frame, cos_b, sin_b = _cone_frames(np.asarray(cone_axis, np.float32), cone_cos)
    return emitter_cos_ub_framed(c, h, margin, frame, cos_b, sin_b)


def emitter_cos_ub_framed(c, h, margin, frame, cos_b, sin_b):
    """emitter_cos_ub with the cones' frames (R,3,3) and widened cos_b,
    sin_b (R,) already made by _cone_frames (e.g. once per node or per
    block and gathered per pair)."""
    return _emitter_cos_cols(_frame_cols(frame), cos_b, sin_b, *_doubled_box(c, h, margin))


# ---------------------------------------------------------------------------
# spot lights' cones (omni nodes)

SPOT_COLS = 15          # spot_table columns: frame (9), cos_b, sin_b, cos_half min, max, blend min, |axis| max
SPOT_COS_ABS = 1e-6     # added to the cosine bound before the spot's smoothstep (float32 cos_axis)
SPOT_WIDTH_REL = 1e-6   # taken off the smoothstep's width (float32 (1 - cos_half) blend)


def spot_table(cones) -> np.ndarray:
    """(K, SPOT_COLS) float32 rows of lighttree.SpotCones for the omni
    bound: the frame (t, b, axis) of the cone of spot axes widened as every
    cone (_cone_frames), its cos_b, sin_b, then cos_half_min,
    cos_half_max, blend_min, axis_norm."""
    k = cones.axis.shape[0]
    frame, cos_b, sin_b = _cone_frames(np.asarray(cones.axis, np.float32), cones.cos_o)
    out = np.empty((k, SPOT_COLS), np.float32)
    out[:, 0:9] = frame.reshape(k, 9)
    out[:, 9] = cos_b
    out[:, 10] = sin_b
    out[:, 11] = cones.cos_half_min
    out[:, 12] = cones.cos_half_max
    out[:, 13] = cones.blend_min
    out[:, 14] = cones.axis_norm
    return out


def _spot_factor_ub(cos_ub, spot) -> np.ndarray:
    """(r,) float32 >= Cycles' spot factor (shading.spot_factor) of every
    light of the pairs' nodes, from cos_ub (r,) >= max(0, cos(-wi, n)) over
    the box of directions and the cone of spot axes n (_emitter_cos_cols
    about the cone of theta_o) and the nodes' spot rows (r, SPOT_COLS).

    The factor smoothstep((cos_axis - cos_half) / ((1 - cos_half) blend)) is
    0 unless cos_axis > cos_half, i.e. unless the directions come within
    theta_o + theta_e of the node's axis, and rises with cos_axis; over the
    node's lights (cos_axis = |a| cos <= |a|_max cos_ub, any sign):
        t <= (|a|_max cos_ub - cos_half_min) / ((1 - cos_half_max) blend_min),
    a step (cos_ub |a|_max > cos_half_min) when that width is 0; a node
    with a plain omni light (cos_half_min = -2, blend 0) gets 1."""
    cu = cos_ub.astype(np.float64) * spot[:, 14] + SPOT_COS_ABS
    num = cu - spot[:, 11]                                         # cos_axis - cos_half_min
    width = (1.0 - spot[:, 12].astype(np.float64)) * spot[:, 13] * (1 - SPOT_WIDTH_REL)
    smooth = width > 0
    u = np.clip(np.divide(num, width, out=np.ones_like(num), where=smooth), 0, 1)
    f = u * u * (3 - 2 * u)                                        # smoothstep
    f = np.where(smooth, f, num > 0)
    return f.astype(np.float32)


def _spot_cols(spot, c2, s, m2):
    """_spot_factor_ub of the pairs' spot rows (r, SPOT_COLS) over the
    doubled box columns (c2, s, m2) of p - x."""
    frame = [[spot[:, 3 * a + k] for k in range(3)] for a in range(3)]
    return _spot_factor_ub(_emitter_cos_cols(frame, spot[:, 9], spot[:, 10], c2, s, m2), spot)


def spot_factor_ub_box(c, h, margin, spot) -> np.ndarray:
    """_spot_factor_ub over the box of vectors p - x of centre c, half h
    (R,3) (a point's or a block's: blockcuts.group_upper_bound_mg), margin
    (R,), spot (R, SPOT_COLS) the nodes' spot_table rows."""
    return _spot_cols(np.asarray(spot, np.float32), *_doubled_box(c, h, margin))


def _upper_bound_chunk(kind, points, sel, bbox_min, bbox_max, cone, any_glossy, min_d2=0.0, widen=0.0,
                       spot=None):
    # (kind "material": the material term alone, M_ub over the directions
    # from x to the box, for soft_inside_bound)
    x = None if kind == "directional" else _pick(points.position, sel)
    lo, nhi, c2, s, m2 = _box(bbox_min, bbox_max, x)
    # Material term (sec. 4.1): rho_d/pi + rho_s (n+2)/(2pi) cos_lobe_ub^n,
    # times the receiver cosine bound cos_ub(normal), each by the box trick.
    cos_recv = _cos_ub_cols(_frame_cols(_pick(points.frame_normal, sel)), c2, s, m2)
    mat = _pick(points.diffuse, sel) * INV_PI
    glossy = _glossy_rows(points, sel, any_glossy)
    lg = None
    if glossy is not None:
        gi, rows = glossy
        lobe, lg, spec = _glossy_lobe(points, rows, gi, c2, s, m2, widen)
        mat[gi] += scale_rows(spec.copy(), lobe)
    scale_rows(mat, cos_recv)
    if lg is not None:
        mat[gi] += scale_rows(spec, lg)
    if kind in ("directional", "material"):
        # G = 1
        mat *= BOUND_INFLATE
        return mat
    g, inside = _geometric(lo, nhi, min_d2)
    if cone is not None:
        g *= _emitter_cos_cols(*cone, c2, s, m2)
    if spot is not None:
        g *= _spot_cols(spot, c2, s, m2)       # the spots' cones (omni)
    ii = np.flatnonzero(inside) if inside.any() else None
    if ii is not None:
        pos_in = np.take(mat, ii, axis=0) > 0
    with np.errstate(invalid="ignore", over="ignore"):
        scale_rows(mat, g)
    if ii is not None:
        # x inside the node's box: the bound is infinite (refine the node)
        mat[ii] = np.where(pos_in, np.float32(np.inf), np.float32(0))
    return mat


def upper_bound_mg(kind: str, points: ShadingPoints, point_idx, bbox_min, bbox_max,
                   cone_axis=None, cone_cos=None, min_d2: float = 0.0, widen: float = 0.0,
                   soft_ball=None, spot=None) -> np.ndarray:
    """Upper bound of M*G over all lights of a node, for R pairs.

    kind: "omni", "oriented" or "directional".
    points: ShadingPoints; point_idx (R,) int (None: the R points in order).
    bbox_min, bbox_max (R,3): the node's box of light positions (of unit
        directions for directional lights), gathered for the pairs.
    cone_axis (R,3), cone_cos (R,): the node's cone of light normals
        (oriented only; None = whole sphere).
    min_d2: clamped VPLs (Scene.vpl_clamp^2): G uses max(d^2, min_d2).
    soft_ball (R,15) or None: the nodes' rows of sphere_lights.node_soft_balls
        (oriented: the bound is the max with soft_inside_bound's; a node of
        one spot's lights takes its cone, soft_spot_rows).
    spot (R, SPOT_COLS) or None: the nodes' spot_table rows (omni: the
        spot factor bounded by the cone of spot axes, _spot_factor_ub).

    Returns (R,3) float32 >= mg of every light of the node (per channel),
    inf where x lies inside or on the node's box (omni, oriented; 0 in a
    channel where the material is black). Error bound of a pair:
    ``luminance(bound * node_intensity)`` (``error_bound`` computes it
    directly from a NodeTable).
    """
    if kind not in LIGHT_KINDS:
        raise ValueError(f"upper_bound_mg: unknown light kind {kind!r}")
    bbox_min = np.asarray(bbox_min, np.float32)
    bbox_max = np.asarray(bbox_max, np.float32)
    n_pairs = bbox_min.shape[0]
    cone = None
    if kind == "oriented" and cone_axis is not None:
        if cone_cos is None:
            raise ValueError("upper_bound_mg: cone_axis given without cone_cos")
        frame, cos_b, sin_b = _cone_frames(np.asarray(cone_axis, np.float32), cone_cos)
    any_glossy = bool(points.glossy.any())
    if point_idx is not None:
        point_idx = np.asarray(point_idx)
    out = np.empty((n_pairs, 3), np.float32)
    for a in range(0, n_pairs, CHUNK):
        b = min(a + CHUNK, n_pairs)
        sel = slice(a, b) if point_idx is None else point_idx[a:b]
        if kind == "oriented" and cone_axis is not None:
            cone = (_frame_cols(frame[a:b]), cos_b[a:b], sin_b[a:b])
        sp = None if spot is None or kind != "omni" else np.asarray(spot[a:b], np.float32)
        out[a:b] = _upper_bound_chunk(kind, points, sel, bbox_min[a:b], bbox_max[a:b], cone,
                                      any_glossy, min_d2, widen, sp)
    if kind == "oriented" and soft_ball is not None and n_pairs:
        soft_ball = np.asarray(soft_ball, np.float32)
        sp = soft_spot_rows(soft_ball)
        if sp.size:
            # (a node of one spot's lights: the spot's cone from the disk points, soft_spot_rows)
            pos = points.position if point_idx is None else _pick(points.position, point_idx)
            f = soft_spot_bound(np.take(pos, sp, axis=0), np.take(soft_ball, sp, axis=0))
            with np.errstate(invalid="ignore"):
                v = out[sp] * f[:, None]
            out[sp] = np.where(np.isnan(v), np.float32(np.inf), v)
        rows, ub = soft_inside_bound(points, point_idx, soft_ball,
                                     None if cone_axis is None else np.asarray(cone_axis, np.float32),
                                     None if cone_axis is None else np.asarray(cone_cos, np.float32))
        if rows is not None:
            pos = points.position if point_idx is None else _pick(points.position, point_idx)
            only = soft_disk_only(np.take(pos, rows, axis=0), np.take(soft_ball, rows, axis=0))
            # (every pair of the node is the disk's: its bound alone; else the max of both)
            out[rows] = np.where(only[:, None], ub, np.maximum(out[rows], ub))
    return out


SOFT_ONLY_REL = 1e-4     # relative to the map radius: taken off it for soft_disk_only (float32 distances)


def soft_disk_only(x, soft_rows, x_hi=None) -> np.ndarray:
    """(F,) bool: every pair of points x (F,3) (or of every point of the
    boxes [x, x_hi], x_hi (F,3): block cuts' groups) with the nodes of soft_rows
    (F,15) (sphere_lights.node_soft_balls rows) is a disk pair
    (sphere_lights.inside_disk): the node's lights belong to one Soft
    Falloff sphere (column 8 >= 0, and column 14: no other light) and x
    lies within its disk map radius
    of every point of the box of centres (the float32 centres eval_mg
    forms, y - r n_y, lie in it; the map radius is column 6 less the box's
    width, its padding, less SOFT_ONLY_REL of it). There the node's usual
    bound (the sphere's lights themselves, without the spot's cone) bounds
    nothing that is shaded: soft_inside_bound's alone holds."""
    sr = np.asarray(soft_rows)
    lo, hi = sr[:, 0:3], sr[:, 3:6]
    x_hi = x if x_hi is None else x_hi
    far = np.maximum(np.abs(x_hi - lo), np.abs(hi - x)).astype(np.float64)  # x to the box's farthest corner
    far2 = np.einsum("ij,ij->i", far, far)
    rk = (sr[:, 6].astype(np.float64) - (hi - lo).max(axis=1)) * (1 - SOFT_ONLY_REL)
    return (sr[:, 8] >= 0) & (sr[:, 14] > 0) & (rk > 0) & (far2 < rk * rk)


_ALL_LO = np.full((1, 3), -1, np.float32)    # the box [-1, 1]^3 of every unit direction
_ALL_HI = np.full((1, 3), 1, np.float32)


def soft_inside_bound(points: ShadingPoints, point_idx, soft_rows, cone_axis=None, cone_cos=None) -> tuple:
    """Points inside a Soft Falloff sphere or near it (sphere_lights.inside_disk):
    a pair's M*G there is f(wi) max(0, n.wi) cos_d / (4 t^2), cos_d = d / t,
    t = |y' - x| >= d = |x - c|, so <= M_ub d / (4 t_min^3) with M_ub the
    material bound over the directions to a box holding the disk points
    y', times the spot's (_spot_cone_bound). For R pairs, soft_rows (R, 15)
    their nodes' rows of sphere_lights.node_soft_balls: the pairs with x
    within the map radius of the box of the centres, and their bound (F,3)
    (inf at d = 0 where M_ub > 0). Without the node's cone of normals, or
    for a node of several spheres: t_min = d_box (x's distance to the box of
    centres), y' in the box of the balls. With cone_axis (R,3), cone_cos
    (R,) (the nodes' cones, one sphere): the node's lights n_y lie within
    beta of the axis, so their angle theta from the pole p = (x - c) / d
    lies in [alpha - beta, alpha + beta] (alpha = angle(axis, p)) and
    their azimuth within asin(sin beta / sin alpha) of the axis's (alpha >
    beta): the images y' = c + r sin(theta / 2) u lie in an annular sector
    of radii rho in [r sin(theta_1 / 2), r sin(theta_2 / 2)], inside a ball
    (m, R_s), and t^2 = d^2 + rho^2 >= t_min^2 = d^2 + rho_1^2: the bound
    shrinks down the sphere's subtree. Returns (rows (F,), bound (F,3))
    or (None, None)."""
    pos = points.position if point_idx is None else _pick(points.position, point_idx)
    lo, hi, r = soft_rows[:, 0:3], soft_rows[:, 3:6], soft_rows[:, 6]
    gap = np.maximum(np.maximum(lo - pos, pos - hi), 0)            # (R,3) x to the centres' box
    d2 = np.einsum("ij,ij->i", gap, gap)
    rows = np.flatnonzero(d2 < r * r)
    if not rows.size:
        return None, None
    pt = rows if point_idx is None else np.take(point_idx, rows)
    f = rows.size
    sr = np.take(soft_rows, rows, axis=0)
    x = np.take(pos, rows, axis=0)
    # default: y' in the box of the spheres' balls, t >= d_box (G <= 1 / (4 d_box^2))
    ball_lo = sr[:, 0:3] - sr[:, 7:8]
    ball_hi = sr[:, 3:6] + sr[:, 7:8]
    centre = (sr[:, 0:3].astype(np.float64) + sr[:, 3:6]) * 0.5
    radius = sr[:, 7].astype(np.float64) + np.abs(sr[:, 3:6] - sr[:, 0:3]).max(axis=1)
    d2 = np.take(d2, rows).astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(d2 > 0, 0.25 / d2, np.inf)                  # 1 / (4 d^2)
    if cone_axis is not None:
        one = np.flatnonzero(sr[:, 8] >= 0)
        if one.size:
            sec = _disk_sector(x[one], sr[one], np.take(cone_axis, rows, axis=0)[one],
                               np.take(cone_cos, rows)[one])
            if sec is not None:
                k, m, rs, gk = sec
                sel = one[k]
                # (the sector's ball and the sphere's both hold the images: the boxes' intersection, the smaller ball)
                ball_lo[sel] = np.maximum(ball_lo[sel], (m - rs[:, None]).astype(np.float32))
                ball_hi[sel] = np.minimum(ball_hi[sel], (m + rs[:, None]).astype(np.float32))
                small = rs < radius[sel]
                centre[sel[small]], radius[sel[small]] = m[small], rs[small]
                g[sel] = np.minimum(g[sel], gk)
    mat = np.empty((f, 3), np.float32)
    any_glossy = bool(points.glossy.any())
    for a in range(0, f, CHUNK):
        b = min(a + CHUNK, f)
        mat[a:b] = _upper_bound_chunk("material", points, pt[a:b], ball_lo[a:b], ball_hi[a:b], None, any_glossy)
    with np.errstate(invalid="ignore", over="ignore"):
        g *= _spot_cone_bound(x, sr, centre, radius)
        g32 = g.astype(np.float32) * BOUND_INFLATE
        out = mat * g32[:, None]
    out[mat == 0] = 0
    return rows, out


def soft_group_bound(p_lo, p_hi, soft_rows, cone_axis, cone_cos) -> tuple:
    """soft_inside_bound for block cuts' groups (blockcuts._soft_inside_groups):
    every point x of the boxes [p_lo, p_hi] (F,3) with the nodes of
    soft_rows (F,15) (node_soft_balls rows; cone_axis (F,3), cone_cos (F,)
    the nodes' cones of normals). The pairs (rows (G,)) whose box comes
    within the map radius of the box of centres; per row the box [wi_lo,
    wi_hi] (G,3) of the vectors y' - x from the points to the disk points
    (for the block's material bound over them), g (G,) float64 >= the
    geometric term d / (4 t^3) times the spot's cone over every point, and
    only (G,) bool (soft_disk_only: every pair the disk's). As for one
    point, with x the box's centre: the sector of a one-sphere node over
    the box's poles (_disk_sector) else the balls' box (t >= the boxes'
    distance); the spot's cone from the ball of disk points widened by the
    box's half-diagonal (_spot_cone_bound). Returns (rows, wi_lo, wi_hi, g, only)
    or None."""
    sr = np.asarray(soft_rows)
    lo, hi, r = sr[:, 0:3], sr[:, 3:6], sr[:, 6]
    gap = np.maximum(np.maximum(lo - p_hi, p_lo - hi), 0)              # box to box
    d2 = np.einsum("ij,ij->i", gap, gap)
    rows = np.flatnonzero(d2 < r * r)
    if not rows.size:
        return None
    sr = np.take(sr, rows, axis=0)
    plo = np.take(p_lo, rows, axis=0).astype(np.float64)
    phi = np.take(p_hi, rows, axis=0).astype(np.float64)
    xc = (plo + phi) * 0.5
    spread = np.sqrt(np.einsum("ij,ij->i", phi - plo, phi - plo)) * 0.5 * (1 + 1e-6)
    ball_lo = (sr[:, 0:3] - sr[:, 7:8]).astype(np.float64)
    ball_hi = (sr[:, 3:6] + sr[:, 7:8]).astype(np.float64)
    centre = (sr[:, 0:3].astype(np.float64) + sr[:, 3:6]) * 0.5
    radius = sr[:, 7].astype(np.float64) + np.abs(sr[:, 3:6] - sr[:, 0:3]).max(axis=1)
    d2 = np.take(d2, rows).astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(d2 > 0, 0.25 / d2, np.inf)                          # 1 / (4 d^2)
    one = np.flatnonzero(sr[:, 8] >= 0)
    if one.size:
        sec = _disk_sector(xc[one], sr[one], np.take(cone_axis, rows, axis=0)[one],
                           np.take(cone_cos, rows)[one], (plo[one], phi[one]))
        if sec is not None:
            k, m, rs, gk = sec
            sel = one[k]
            # (the sector's ball and the sphere's both hold the images: the boxes' intersection, the smaller ball)
            ball_lo[sel] = np.maximum(ball_lo[sel], m - rs[:, None])
            ball_hi[sel] = np.minimum(ball_hi[sel], m + rs[:, None])
            small = rs < radius[sel]
            centre[sel[small]], radius[sel[small]] = m[small], rs[small]
            g[sel] = np.minimum(g[sel], gk)
    with np.errstate(invalid="ignore", over="ignore"):
        g *= _spot_cone_bound(xc, sr, centre, radius + spread)
    # y' - x in [ball_lo - p_hi, ball_hi - p_lo] (float32 rounding outwards)
    wi_lo = np.nextafter((ball_lo - phi).astype(np.float32), np.float32(-np.inf))
    wi_hi = np.nextafter((ball_hi - plo).astype(np.float32), np.float32(np.inf))
    only = soft_disk_only(np.take(p_lo, rows, axis=0), sr, np.take(p_hi, rows, axis=0))
    return rows, wi_lo, wi_hi, g, only


SECTOR_ANGLE = 1e-4       # radians added to the cone and azimuth half-angles (float32 normals and cones)
SECTOR_REL = 1e-4         # relative to r: added to the sector's ball, taken off its inner radius
SECTOR_POLE_COS = 1e-3    # a box's poles within gamma < acos of it of p (the cone convex; block cuts' groups)


def _disk_sector(x, sr, axis, cos_b, box=None):
    """soft_inside_bound's sector of disk images for one-sphere nodes: x
    (F,3), sr (F,15) node_soft_balls rows, the nodes' normal cones axis
    (F,3), cos_b (F,); box (p_lo, p_hi) (F,3) each or None: the points
    lie in that box, x its centre (block cuts' groups: soft_group_bound).
    Returns (k (K,) the rows with every point's pole known within gamma <
    pi / 2, m (K,3) and R_s (K,) the ball holding the sector (float64), G
    bound d / (4 t_min^3) (K,)) or None.

    The pole p' = (x' - c') / |x' - c'| of a point x' and of the centre
    eval_mg forms (c', in the box of centres, within pad of its centre c)
    lies within gamma of p = (x - c) / d: one point, gamma = asin(4 pad /
    d) (d > 4 pad); a box of points, x' - c' lies in the box V = [p_lo -
    hi, p_hi - lo] and gamma is the largest angle of V's 8 corners from p
    (below pi / 2 the cone {v: angle(v, p) <= gamma} is convex, so it holds
    V). With R the rotation taking p' to p (angle <= gamma), R n_y lies
    within beta + gamma of the axis, its image about p in the sector of
    that cone, and the true image is that rotated back by R^-1 (the map
    commutes with rotations), which moves a point at radius rho <= rho_2
    by <= gamma rho_2: R_s grows by it (and by sqrt(3) pad, c' - c). The
    distance d' = |x' - c'| lies in [d - 2 pad, d + 2 pad] (one point) or
    [V's distance to 0, its farthest corner's] (a box)."""
    x = x.astype(np.float64)
    pad = np.abs(sr[:, 3:6] - sr[:, 0:3]).max(axis=1).astype(np.float64)
    c = (sr[:, 0:3].astype(np.float64) + sr[:, 3:6]) * 0.5
    r_hi = sr[:, 7].astype(np.float64) + pad
    r_lo = np.maximum(sr[:, 7].astype(np.float64) - 2 * pad, 0)
    v = x - c
    d = np.sqrt(np.einsum("ij,ij->i", v, v))
    if box is None:
        k = np.flatnonzero(d > 4 * pad)                   # (x at the centre: the default, inf)
        if not k.size:
            return None
        d = d[k]
        gamma = np.arcsin(4 * pad[k] / d)
        d_lo, d_hi = d - 2 * pad[k], d + 2 * pad[k]
    else:
        # V = [p_lo - hi, p_hi - lo]: its 8 corners (F,8,3), their cosines from p = v / d
        v_lo = box[0].astype(np.float64) - sr[:, 3:6]
        v_hi = box[1].astype(np.float64) - sr[:, 0:3]
        bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1               # (8,3)
        corner = np.where(bits[None, :, :] == 1, v_hi[:, None, :], v_lo[:, None, :])
        norm = np.sqrt(np.einsum("ijk,ijk->ij", corner, corner))
        with np.errstate(divide="ignore", invalid="ignore"):
            cos_c = np.einsum("ijk,ik->ij", corner, v) / (norm * d[:, None])
        cmin = np.where(np.isfinite(cos_c), cos_c, -1).min(axis=1)
        k = np.flatnonzero((d > 0) & (cmin > SECTOR_POLE_COS))
        if not k.size:
            return None
        d = d[k]
        gamma = np.arccos(np.minimum(cmin[k], 1))
        gap = np.maximum(np.maximum(v_lo[k], -v_hi[k]), 0)                        # V to the origin
        d_lo, d_hi = np.sqrt(np.einsum("ij,ij->i", gap, gap)), norm[k].max(axis=1)
    v, c, r_hi, r_lo = v[k], c[k], r_hi[k], r_lo[k]
    p = v / d[:, None]
    ax = axis[k].astype(np.float64)
    ax /= np.maximum(np.linalg.norm(ax, axis=1), 1e-300)[:, None]
    cos_a = np.clip(np.einsum("ij,ij->i", ax, p), -1, 1)
    alpha = np.arccos(cos_a)
    # (+ the pole's uncertainty gamma: the docstring)
    beta = np.arccos(np.clip(np.asarray(cos_b, np.float64)[k], -1, 1)) + SECTOR_ANGLE + gamma
    th1 = np.maximum(alpha - beta, 0)
    th2 = np.minimum(alpha + beta, np.pi)
    eps = SECTOR_REL * r_hi
    rho1 = np.maximum(r_lo * np.sin(th1 * 0.5) - eps, 0)
    rho2 = r_hi * np.sin(th2 * 0.5) + eps
    # azimuth: within asin(sin beta / sin alpha) of the axis's, when the cone holds neither pole
    part = (alpha > beta) & (alpha + beta < np.pi)
    sin_a = np.sin(alpha)
    dphi = np.where(part, np.arcsin(np.clip(np.sin(np.minimum(beta, np.pi / 2)) / np.maximum(sin_a, 1e-300),
                                            0, 1)) + SECTOR_ANGLE, np.pi)
    u0 = ax - cos_a[:, None] * p
    nu = np.linalg.norm(u0, axis=1)
    narrow = part & (dphi < np.pi / 2) & (nu > 1e-9)
    u0 = u0 / np.maximum(nu, 1e-300)[:, None]
    # the ball: centre c (full annulus) radius rho2, or m = c + rho_c u0 with
    # R_s^2 = max over rho in {rho1, rho2} of rho^2 + rho_c^2 - 2 rho rho_c cos(dphi)
    rc = np.where(narrow, 0.5 * (rho1 + rho2), 0)
    cd = np.cos(np.minimum(dphi, np.pi / 2))
    rs2 = np.maximum(rho1 * rho1 + rc * rc - 2 * rho1 * rc * cd, rho2 * rho2 + rc * rc - 2 * rho2 * rc * cd)
    rs = np.where(narrow, np.sqrt(rs2), rho2) + eps
    rs += gamma * rho2 + np.sqrt(3) * pad[k]             # (R^-1 and c' - c: the docstring)
    m = c + rc[:, None] * u0
    # cos_d / (4 t^2) = d / (4 (d^2 + rho^2)^1.5) <= at rho1, d' in [d_lo, d_hi]: that
    # function of d peaks at rho1 / sqrt(2)
    dd = np.clip(rho1 / np.sqrt(2), d_lo, d_hi)
    t2 = dd * dd + rho1 * rho1
    gk = dd / (4 * t2 * np.sqrt(t2))
    return k, m, rs, gk


SPOT_COS_EPS = 1e-5   # added to the cone cosine bound (float32 rounding of the disk point's direction)


def _spot_cone_bound(x, sr, centre, radius) -> np.ndarray:
    """(F,) float64 >= the spot factor of every disk pair (inside_disk) of
    points x (F,3) with nodes whose lights belong to one spot sphere (sr
    (F,15) node_soft_balls rows; 1 for the other rows) and whose disk
    points y' lie in the ball (centre (F,3), radius (F,)): the directions
    x - y' lie within sigma = asin(radius / D) of x - centre (D = |x -
    centre| > radius), so cos_axis = dot(x - y', axis) / |x - y'| <=
    cos(max(0, theta - sigma)), theta the angle of x - centre from the
    axis (Cycles' light tree bounds a spot the same way,
    spot_light_tree_parameters); the factor smoothstep((cos_axis -
    cos_half) / ((1 - cos_half) blend)) is monotone in cos_axis."""
    out = np.ones(x.shape[0])
    spot = np.flatnonzero((sr[:, 8] >= 0) & (sr[:, 12] >= -1))
    if not spot.size:
        return out
    s = sr[spot].astype(np.float64)
    rr = np.asarray(radius, np.float64)[spot]
    v = x[spot].astype(np.float64) - centre[spot]
    d = np.sqrt(np.einsum("ij,ij->i", v, v))
    cos_t = np.einsum("ij,ij->i", v, s[:, 9:12]) / np.maximum(d, 1e-300)
    sin_s = np.minimum(rr / np.maximum(d, 1e-300), 1)
    cos_s = np.sqrt(1 - sin_s * sin_s)
    sin_t = np.sqrt(np.maximum(1 - cos_t * cos_t, 0))
    # cos(theta - sigma) = cos_t cos_s + sin_t sin_s, 1 where theta <= sigma
    ub = np.where((cos_t >= cos_s) | (rr >= d), 1.0, cos_t * cos_s + sin_t * sin_s) + SPOT_COS_EPS
    u = np.clip((ub - s[:, 12]) * s[:, 13], 0, 1)
    out[spot] = u * u * (3 - 2 * u)                                    # smoothstep
    return out


def soft_spot_bound(x, soft_rows, spread=None) -> np.ndarray:
    """(F,) float32: _spot_cone_bound with the disk points anywhere in the
    spheres' balls (the padded ball of the one sphere); spread (F,) or
    None: the points lie within it of x (a block's box: its half-diagonal,
    which widens the ball of directions as the disk points' ball does)."""
    sr = np.asarray(soft_rows)
    centre = (sr[:, 0:3].astype(np.float64) + sr[:, 3:6]) * 0.5
    radius = sr[:, 7].astype(np.float64) + np.abs(sr[:, 3:6] - sr[:, 0:3]).max(axis=1)
    if spread is not None:
        radius = radius + np.asarray(spread, np.float64)
    return _spot_cone_bound(np.asarray(x), sr, centre, radius).astype(np.float32)


def soft_spot_rows(soft_rows) -> np.ndarray:
    """(S,) the rows of soft_rows (node_soft_balls rows) whose node's
    lights are all one Soft Falloff spot's (column 8 >= 0, 14 > 0, a cone:
    12 >= -1): every pair of such a node, the disk's or not, carries the
    spot's smoothstep of the direction from a disk point y' to x
    (sphere_lights._disk_cos_axis, inside_disk), so the node's usual bound
    times soft_spot_bound still bounds it (the factor <= 1 left out of the
    usual bound, the horizon factor, stays out)."""
    sr = np.asarray(soft_rows)
    return np.flatnonzero((sr[:, 8] >= 0) & (sr[:, 14] > 0) & (sr[:, 12] >= -1))


class NodeTable:
    """Per-node quantities of light-tree nodes (K nodes) packed for the pair
    gathers of ``error_bound`` (one np.take of a row per pair).

    base (K,9) float32: bbox_min (3), bbox_max (3), intensity * LUMINANCE / pi
    (3). cone (K,11) float32 or None: the frame rows t, b, axis (9) of the
    normal cone and the widened cone's cos_b, sin_b (see emitter_cos_ub).
    soft_ball (K,15) float32 or None: sphere_lights.node_soft_balls (the
    oriented nodes' bound adds soft_inside_bound's).
    spot (K, SPOT_COLS) float32 or None: spot_table rows (the omni nodes'
    cones of spot axes; None: no spot light).
    """

    def __init__(self, bbox_min, bbox_max, intensity, cone_axis=None, cone_cos=None, soft_ball=None,
                 spot=None):
        bbox_min = np.asarray(bbox_min, np.float32)
        k = bbox_min.shape[0]
        base = np.empty((k, 9), np.float32)
        base[:, 0:3] = bbox_min
        base[:, 3:6] = bbox_max
        base[:, 6:9] = np.asarray(intensity, np.float32) * (LUMINANCE * INV_PI)
        self.base = base
        self.soft_ball = None if soft_ball is None else np.asarray(soft_ball, np.float32)
        self.spot = None if spot is None else np.asarray(spot, np.float32)
        self.cone = None
        if cone_axis is not None:
            frame, cos_b, sin_b = _cone_frames(np.asarray(cone_axis, np.float32), cone_cos)
            cone = np.empty((k, 11), np.float32)
            cone[:, 0:9] = frame.reshape(k, 9)
            cone[:, 9] = cos_b
            cone[:, 10] = sin_b
            self.cone = cone


def _error_chunk(kind, points, pt, table, nodes, any_glossy, out, min_d2=0.0, widen=0.0):
    node = np.take(table.base, nodes, axis=0)
    x = None if kind == "directional" else np.take(points.position, pt, axis=0)
    lo, nhi, c2, s, m2 = _box(node[:, 0:3], node[:, 3:6], x)
    cg = _cos_ub_cols(_frame_cols(np.take(points.frame_normal, pt, axis=0)), c2, s, m2)
    # luminance of the material bound times the node intensity, / pi folded
    # into the table: rho_d . I_lum + (pi lobe) rho_s . I_lum
    il = [node[:, 6 + k] for k in range(3)]
    d = np.take(points.diffuse, pt, axis=0)
    mat = d[:, 0] * il[0]
    t = d[:, 1] * il[1]
    mat += t
    np.multiply(d[:, 2], il[2], out=t)
    mat += t
    glossy = _glossy_rows(points, pt, any_glossy)
    lobe = lg = None
    if glossy is not None:
        gi, rows = glossy
        lobe, lg, sp = _glossy_lobe(points, rows, gi, c2, s, m2, widen)
        ilg = np.take(node, gi, axis=0)
        sdot = sp[:, 0] * ilg[:, 6]
        sdot += sp[:, 1] * ilg[:, 7]
        sdot += sp[:, 2] * ilg[:, 8]
        if lg is not None:
            # GGX rows: their bound is not multiplied by the receiver cosine:
            # lg / cg (cg > 0; where cg == 0 every light is below the horizon, M = 0)
            cgg = np.take(cg, gi)
            lg = np.divide(lg, cgg, out=np.zeros_like(lg), where=cgg > 0) * np.float32(1 + 1e-6)
            lobe = lobe + lg
        sdot *= lobe
        sdot *= np.float32(np.pi)
        mat[gi] += sdot
    if kind == "directional":
        cg *= BOUND_INFLATE
        np.multiply(cg, mat, out=out)
        return
    g, inside = _geometric(lo, nhi, min_d2)
    if kind == "oriented" and table.cone is not None:
        cone = np.take(table.cone, nodes, axis=0)
        frame = [[cone[:, 3 * a + k] for k in range(3)] for a in range(3)]
        g *= _emitter_cos_cols(frame, cone[:, 9], cone[:, 10], c2, s, m2)
    if kind == "omni" and table.spot is not None:
        g *= _spot_cols(np.take(table.spot, nodes, axis=0), c2, s, m2)   # the spots' cones
    ii = np.flatnonzero(inside) if inside.any() else None
    if ii is not None:
        # x inside the node's box: infinite where some channel of the
        # material bound times the receiver cosine bound is positive (as
        # luminance(upper_bound_mg * I)); glossy points have rho_s > 0.
        pos = np.take(d, ii, axis=0).max(axis=1) > 0
        if lobe is not None:
            gpos = np.zeros(pt.shape[0], bool)
            gpos[gi] = lobe > 0
            pos |= np.take(gpos, ii)
        pos &= np.take(cg, ii) > 0
    with np.errstate(invalid="ignore", over="ignore"):
        cg *= g
        np.multiply(cg, mat, out=out)
    if ii is not None:
        out[ii] = np.where(pos, np.float32(np.inf), np.float32(0))
    if kind == "oriented" and table.soft_ball is not None:
        sb = np.take(table.soft_ball, nodes, axis=0)
        sp = soft_spot_rows(sb)
        if sp.size:
            # (a node of one spot's lights: the spot's cone from the disk points; inf * 0 = nan -> inf below)
            with np.errstate(invalid="ignore"):
                out[sp] *= soft_spot_bound(np.take(x, sp, axis=0), np.take(sb, sp, axis=0))
        # points possibly inside a Soft Falloff sphere of the node: the disk's pairs
        cone = None if table.cone is None else np.take(table.cone, nodes, axis=0)
        rows, ub = soft_inside_bound(points, pt, sb,
                                     None if cone is None else cone[:, 6:9], None if cone is None else cone[:, 9])
        if rows is not None:
            il = np.take(node[:, 6:9], rows, axis=0)            # intensity LUMINANCE / pi
            with np.errstate(invalid="ignore"):
                e = np.einsum("ij,ij->i", ub, il) * np.float32(np.pi)
            e = np.where(np.isnan(e), np.float32(np.inf), e)
            only = soft_disk_only(np.take(x, rows, axis=0), np.take(sb, rows, axis=0))
            # (every pair of the node is the disk's: its bound alone; else the max of both)
            out[rows] = np.where(only, e, np.maximum(np.take(out, rows), e))
    nan = np.isnan(out)
    if nan.any():
        out[nan] = np.inf


def error_bound(kind: str, points: ShadingPoints, point_idx, table: NodeTable, node_idx,
                min_d2: float = 0.0, diffuse_only: bool = False, widen: float = 0.0) -> np.ndarray:
    """Error bound (R,) float32 of R (point, node) pairs of one light kind:
    ``luminance(upper_bound_mg(...) * node_intensity)`` with the node arrays
    from ``table`` (NodeTable over the node space of node_idx), up to float32
    rounding; inf where upper_bound_mg is infinite (or nan) in a channel.

    point_idx, node_idx (R,) int. min_d2: as in upper_bound_mg (clamped VPLs).
    diffuse_only: the lights light the diffuse lobe only (VPLs, eval_mg).
    widen: directional lights' widened lobes (_glossy_lobe; 0 = none)."""
    if kind not in LIGHT_KINDS:
        raise ValueError(f"error_bound: unknown light kind {kind!r}")
    point_idx = np.asarray(point_idx)
    node_idx = np.asarray(node_idx)
    n_pairs = node_idx.shape[0]
    out = np.empty(n_pairs, np.float32)
    any_glossy = bool(points.glossy.any()) and not diffuse_only
    for a in range(0, n_pairs, CHUNK):
        b = min(a + CHUNK, n_pairs)
        _error_chunk(kind, points, point_idx[a:b], table, node_idx[a:b], any_glossy, out[a:b], min_d2, widen)
    return out
