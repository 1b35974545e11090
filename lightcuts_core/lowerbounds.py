"""Lower bounds of M*G over every light of a light-tree node.

Lower bounds (De Bodt & Dutre 2008, sec. 3.1, second problem): when a node is
certainly fully visible from x (its shaft is empty, see shaft.py), the
node's error is bounded by

    (M_ub G_ub - M_lb G_lb) * I_C      instead of   M_ub G_ub * I_C,

(Walter et al. 2005, sec. 4.1 for the upper bound, bounds.py). This module is
the mirror of ``bounds.upper_bound_mg``: every minimum instead of every
maximum, all lights assumed visible (V = 1), vectorised over R (shading
point, node) pairs:

    receiver cosine  cos_r,min over the box of light positions (0 if the box
                     reaches the tangent plane of x),
    distance         d_max = distance to the box's farthest corner,
                     G >= 1 / d_max^2 (omni, oriented),
    emitter cosine   (oriented) cos(theta_max + beta), theta_max the largest
                     angle between the cone axis and x - p over the box,
                     beta the cone's half-angle; 0 if theta_max + beta
                     reaches pi/2 (the horizon of some emitter),
    spot factor      (omni) 1 where the caller guarantees that every light
                     of the node is a plain omni light (``spot_free``), else
                     0: nodes do not store the spot cones, so no better
                     bound is proved for spots,
    material         M >= (rho_d / pi + rho_s (n+2)/(2 pi) cos_l,min^n) cos_r,min
                     with cos_l,min the minimum cosine to the mirror
                     direction r over the box (0 when the box reaches the
                     lobe's horizon, which for glossy points far from the
                     peak makes the glossy term's minimum simply 0).
    directional      G = 1, cosines over the box of unit directions.

Minimum cosine over a box, "the box trick" reversed: in an orthonormal frame
(t, b, z) about the axis of interest the box of vectors v projects to the
intervals [m_x, M_x], [m_y, M_y], [m_z, M_z]; for m_z > 0 every v in the box
has

    cos(v, z) = v_z / |v| >= m_z / sqrt(X^2 + Y^2 + m_z^2) = cos theta_c,
    X = max(|m_x|, |M_x|), Y = max(|m_y|, |M_y|),

(cos(v, z) increases with v_z and decreases with |v_x|, |v_y|), and
sin theta_c = sqrt(X^2 + Y^2) / sqrt(X^2 + Y^2 + m_z^2) is computed directly
(not as sqrt(1 - cos^2), which loses everything for tiny angles). For unit
directions (directional lights) v_z itself is the cosine: cos >= m_z.

Floating point. eval_mg forms v = p - x in float32; rounding is monotone, so
its v lies in the float32 box [bbox_min - x, bbox_max - x] used here. The
bound itself is computed in float64 from the float32 inputs (frames
re-orthonormalised in float64), i.e. essentially exactly; what remains is
eval_mg's own float32 rounding:
(1) every cosine bound is lowered by COS_EPS = 2e-6 (absolute; eval_mg's
    cosines are dot products of unit float32 vectors, off by ~ 3e-7),
(2) the cone is widened like bounds.py does (cos beta - 4e-7) and its
    sine is computed as sqrt((1 - c)(1 + c)) in float64,
(3) the final bound is deflated: lb * (1 - 1e-4) - 1e-30, clamped at 0
    (relative roundings of the products, quotients, the power exp(n log c),
    and underflow in eval_mg).
"""

from __future__ import annotations

import numpy as np

from .scene import LIGHT_KINDS
from .shading import ShadingPoints, orthonormal_basis

COS_EPS = 2e-6
CONE_COS_WIDEN = 4e-7
LOWER_DEFLATE = 1 - 1e-4
LOWER_ABS_EPS = 1e-30
BOX_MARGIN = 1e-9            # float64 rounding of the projections (relative to |box|_1)

_INV_PI = 1.0 / np.pi
_INV_2PI = 0.5 / np.pi


def _unit64(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(n > 0, n, 1)


def _project(c, h, margin, axis):
    """Interval (lo, hi) of the box (centre c, half extent h, (R,3)) projected
    on unit axes (R,3), widened by margin (R,)."""
    pc = np.einsum("rk,rk->r", c, axis)
    ph = np.einsum("rk,rk->r", h, np.abs(axis)) + margin
    return pc - ph, pc + ph


def _cos_min(c, h, margin, z):
    """Lower bound of cos(v, z) over the box of vectors v (centre c, half h)
    and the sine of the same bounding angle: (cos_lb, sin_ub) (R,) float64;
    cos_lb = 0, sin_ub = 1 where the box reaches z's horizon (m_z <= 0)."""
    z = _unit64(z)
    t, b = orthonormal_basis(z)
    lx, hx = _project(c, h, margin, t)
    ly, hy = _project(c, h, margin, b)
    mz, _ = _project(c, h, margin, z)
    x = np.maximum(np.abs(lx), np.abs(hx))
    y = np.maximum(np.abs(ly), np.abs(hy))
    r2 = x * x + y * y
    length = np.sqrt(r2 + mz * mz)
    ok = mz > 0
    safe = np.where(ok, length, 1.0)
    cos_lb = np.where(ok, mz / safe, 0.0)
    sin_ub = np.where(ok, np.sqrt(r2) / safe, 1.0)
    return cos_lb, sin_ub


def _min_dot(lo, hi, axis):
    """min over the box [lo, hi] (R,3) of axis . v (axis (R,3)), float64."""
    return np.minimum(axis * lo, axis * hi).sum(axis=1)


def _take(a, idx):
    return a if idx is None else np.take(a, idx, axis=0)


def lower_bound_mg(kind: str, points: ShadingPoints, point_idx, bbox_min, bbox_max,
                   cone_axis=None, cone_cos=None, spot_free=None) -> np.ndarray:
    """Lower bound of M*G over all lights of a node (V = 1), for R pairs.

    kind: "omni", "oriented" or "directional".
    points: ShadingPoints; point_idx (R,) int (None: the R points in order).
    bbox_min, bbox_max (R,3): the node's box of light positions (of unit
        directions for directional lights), gathered for the pairs.
    cone_axis (R,3), cone_cos (R,): the node's cone of light normals
        (oriented; None = unknown: the bound is 0).
    spot_free (R,) bool: every light of the node is a plain omni light
        (omni_spot_cos_half < -1; see node_spot_free). Omni only; None = not
        known, the bound is 0 (a spot's factor can be 0 anywhere).

    Returns (R,3) float32 with 0 <= bound <= eval_mg of every light of the
    node (per channel). The glossy term's minimum is included (cos_l,min^n),
    often 0 away from the lobe's peak.
    """
    if kind not in LIGHT_KINDS:
        raise ValueError(f"lower_bound_mg: unknown light kind {kind!r}")
    bmin32 = np.asarray(bbox_min, np.float32)
    bmax32 = np.asarray(bbox_max, np.float32)
    r = bmin32.shape[0]
    if point_idx is not None:
        point_idx = np.asarray(point_idx)
    out = np.zeros((r, 3), np.float32)
    if r == 0:
        return out
    if kind == "omni" and spot_free is None:
        return out
    if kind == "oriented" and (cone_axis is None or cone_cos is None):
        return out

    normal = _take(points.normal, point_idx).astype(np.float64)
    diffuse = _take(points.diffuse, point_idx).astype(np.float64)
    glossy = _take(points.phong, point_idx)
    mapped = getattr(points, "mapped", None)
    if mapped is not None and mapped.any():
        # normal / bump mapped points: the bump shadowing term (shading.py)
        # can reach 0 inside the box; their lower bound is 0
        zero = _take(mapped, point_idx)
        diffuse = np.where(zero[:, None], 0.0, diffuse)
        glossy = glossy & ~zero

    if kind == "directional":
        # wi = the light's (unit) direction d, in the box: cos = n . d
        lo = bmin32.astype(np.float64)
        hi = bmax32.astype(np.float64)
        cos_r = np.maximum(_min_dot(lo, hi, normal) - COS_EPS, 0.0)
        g = np.ones(r)
    else:
        # the float32 box of v = p - x, as eval_mg forms v (see module doc)
        x = _take(points.position, point_idx)
        lo = (bmin32 - x).astype(np.float64)
        hi = (bmax32 - x).astype(np.float64)
        c = 0.5 * (lo + hi)
        h = 0.5 * (hi - lo)
        margin = BOX_MARGIN * (np.abs(c) + h).sum(axis=1)
        cos_r, _ = _cos_min(c, h, margin, normal)
        cos_r = np.maximum(cos_r - COS_EPS, 0.0)
        g = _geometric_lower_bound(kind, lo, hi, c, h, margin, cone_axis, cone_cos, spot_free)

    # material: rho_d / pi (+ the Phong lobe's minimum; a GGX lobe's is bounded by 0) times cos_r,min
    mat = diffuse * _INV_PI
    if glossy.any():
        gi = np.flatnonzero(glossy)
        rows = gi if point_idx is None else point_idx[gi]
        mirror = np.take(points.mirror, rows, axis=0).astype(np.float64)
        if kind == "directional":
            cos_l = _min_dot(lo[gi], hi[gi], mirror)
        else:
            cos_l, _ = _cos_min(c[gi], h[gi], margin[gi], mirror)
        cos_l = np.clip(cos_l - COS_EPS, 0.0, 1.0)
        n = np.take(points.exponent, rows).astype(np.float64)
        with np.errstate(divide="ignore"):
            lobe = np.where(n == 0, 1.0, np.power(cos_l, n))
        lobe *= (n + 2) * _INV_2PI
        mat[gi] += np.take(points.specular, rows, axis=0).astype(np.float64) * lobe[:, None]
    lb = mat * (cos_r * g)[:, None]
    lb = lb * LOWER_DEFLATE - LOWER_ABS_EPS
    np.maximum(lb, 0.0, out=lb)
    out[:] = lb
    return out


def _take_rows(a):
    return np.asarray(a, np.float64)


def _geometric_lower_bound(kind, lo, hi, c, h, margin, cone_axis, cone_cos, spot_free) -> np.ndarray:
    """(R,) float64 <= G times the emitter cosine (oriented) or the spot
    factor (omni: 1 for spot-free nodes, else 0) over the box [lo, hi] of
    v = p - x (centre c, half-size h, margin of _cos_min), for
    lower_bound_mg."""
    # G >= 1 / d_max^2, d_max^2 = sum_k max(lo_k^2, hi_k^2) (the farthest corner)
    d2 = np.maximum(lo * lo, hi * hi).sum(axis=1) * (1 + 1e-12)
    g = np.divide(1.0, d2, out=np.zeros(d2.shape[0]), where=d2 > 0)
    if kind == "omni":
        return g * np.asarray(spot_free, bool)
    # emitter cosine dot(n_l, x - p)/|x - p| over the box of w = x - p
    # (centre -c, half h) about the cone axis: theta <= theta_c, and the
    # angle of n_l to the axis <= beta, so the angle between n_l and w is
    # <= theta_c + beta (triangle inequality on the sphere):
    # cos >= cos(theta_c + beta) = cos_c cos_b - sin_c sin_b.
    cos_t, sin_t = _cos_min(-c, h, margin, _take_rows(cone_axis))
    cb = np.minimum(np.asarray(cone_cos, np.float64), 1.0) - CONE_COS_WIDEN
    whole = cb <= -1
    cb = np.maximum(cb, -1.0)
    sb = np.sqrt((1.0 - cb) * (1.0 + cb))
    cos_e = cos_t * cb - sin_t * sb
    cos_e = np.where((cos_t > 0) & ~whole, cos_e - COS_EPS, 0.0)
    return g * np.maximum(cos_e, 0.0)


def node_spot_free(tree, omni_spot_cos_half) -> np.ndarray:
    """(K,) bool per node of an omni LightTree: every light below the node is
    a plain omni light (omni_spot_cos_half < -1), for ``spot_free``.

    Vectorised: the leaves' flags, then AND over the children, one numpy
    pass per tree level until nothing changes (depth passes)."""
    k = tree.node_left.shape[0]
    flag = np.ones(k, bool)
    leaf = tree.node_light >= 0
    cos_half = np.asarray(omni_spot_cos_half)
    flag[leaf] = cos_half[tree.node_light[leaf]] < -1
    inner = np.flatnonzero(~leaf)
    left, right = tree.node_left[inner], tree.node_right[inner]
    while True:
        new = flag[left] & flag[right]
        if np.array_equal(new, flag[inner]):
            return flag
        flag[inner] = new
