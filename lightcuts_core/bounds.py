"""Upper bounds of M*G over every light of a light-tree node.

Walter et al. 2005, sec. 4.1 (error bounds): the error of a cluster C is
bounded by  M_ub * G_ub * V_ub * I_C  with V_ub = 1. This module returns
M_ub * G_ub per colour channel, vectorised over R (shading point, node)
pairs; the caller gathers the node arrays of the pairs and forms the error
bound ``luminance(bound * node_intensity)``.

Geometric term (sec. 4.1, "Geometric term"): d_min = distance from x to the
node's bounding box; x inside (or on) the box -> the bound is infinite.
    omni         G_ub = 1 / d_min^2   (spot factor <= 1)
    oriented     G_ub = cos_ub(emitter) / d_min^2
    directional  G_ub = 1

Cosines over a box, "the box trick" (sec. 4.1, "Material term"; see
shared/reference/LIGHTCUTS.md): transform the box into a frame whose z axis is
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
(3) widening cone half-angles (cos_b - 4e-7) and adding 1e-6 to the emitter
    cosine bound, and
(4) multiplying the final bound by (1 + 1e-4).
A bound is exactly 0 only when the inflated quantities are still <= 0, i.e.
when every light of the node certainly contributes 0.
"""

from __future__ import annotations

import numpy as np

from .shading import INV_2PI, INV_PI, ShadingPoints, orthonormal_basis, powf, take

# float32 safety factors (see the module docstring)
BOX_MARGIN = np.float32(4e-6)      # absolute, times the box's L1 extent |c| + h
LOBE_INFLATE = np.float32(1 + 1e-6)
CONE_COS_WIDEN = np.float32(4e-7)
EMITTER_COS_EPS = np.float32(1e-6)
BOUND_INFLATE = np.float32(1 + 1e-4)


def _rotated_box(frame: np.ndarray, c: np.ndarray, h: np.ndarray, margin: np.ndarray):
    """Bounding box of the box (centre c (R,3), half extent h (R,3)) expressed
    in the frames ``frame`` (R,A,3) (rows = unit axes), inflated by margin
    (R,). Returns (lo, hi), each (R,A) float32."""
    pc = np.einsum("rak,rk->ra", frame, c)
    ph = np.einsum("rak,rk->ra", np.abs(frame), h)
    ph += margin[:, None]
    return pc - ph, pc + ph


def _cos_ub(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Box trick, clamped: max(0, max cos(angle to z)) over the rotated box
    [lo, hi] (each (R,3), columns x, y, z) -> (R,) float32 in [0, 1].

    Walter et al. 2005, sec. 4.1: cos_ub = M_z / sqrt(mx^2 + my^2 + M_z^2),
    0 if M_z <= 0.
    """
    mz = hi[:, 2]
    # distance of [m_x, M_x] from 0: 0 if it straddles 0, else min(|m_x|, |M_x|)
    gx = np.maximum(np.maximum(lo[:, 0], -hi[:, 0]), 0)
    gy = np.maximum(np.maximum(lo[:, 1], -hi[:, 1]), 0)
    pos = np.maximum(mz, 0)
    den = gx * gx
    den += gy * gy
    den += pos * pos
    np.sqrt(den, out=den)
    return np.divide(pos, den, out=np.zeros_like(pos), where=den > 0)


def _cos_sin_min_angle(lo: np.ndarray, hi: np.ndarray):
    """(cos t, sin t) of t = the smallest angle between z and a vector of the
    rotated box [lo, hi] (each (R,3)); unlike _cos_ub also for boxes entirely
    below the xy plane (needed for cones of emitter normals).

    M_z > 0: the nearest vector is (mx, my, M_z) with the smallest |x|, |y|;
    M_z <= 0: cos = z/|v| is largest with z = M_z and the largest |x|, |y|.
    sin t is computed from the x, y extents directly (accurate near t = 0).
    """
    mz = hi[:, 2]
    above = mz > 0
    gx = np.maximum(np.maximum(lo[:, 0], -hi[:, 0]), 0)
    gy = np.maximum(np.maximum(lo[:, 1], -hi[:, 1]), 0)
    fx = np.maximum(np.abs(lo[:, 0]), np.abs(hi[:, 0]))
    fy = np.maximum(np.abs(lo[:, 1]), np.abs(hi[:, 1]))
    rx = np.where(above, gx, fx)
    ry = np.where(above, gy, fy)
    r2 = rx * rx + ry * ry
    length = np.sqrt(r2 + mz * mz)
    ok = length > 0
    cos_t = np.divide(mz, length, out=np.ones_like(mz), where=ok)
    sin_t = np.divide(np.sqrt(r2), length, out=np.zeros_like(mz), where=ok)
    return cos_t, sin_t


def emitter_cos_ub(c: np.ndarray, h: np.ndarray, margin: np.ndarray,
                   cone_axis: np.ndarray, cone_cos: np.ndarray) -> np.ndarray:
    """Upper bound (R,) of max(0, dot(n_l, (x - p)/|x - p|)) over p in the box
    of vectors p - x (centre c, half h, each (R,3)) and unit normals n_l in
    the cone (cone_axis (R,3), cone_cos (R,) = cos b, <= -1 whole sphere).

    Walter et al. 2005, sec. 4.1 (oriented lights): the box trick about the
    cone axis on the box {x - p} gives theta_min; then cos_ub = 1 if
    theta_min <= b, else cos(theta_min - b) = cos t cos b + sin t sin b
    (triangle inequality on the sphere), computed without acos.
    """
    frame = np.empty((c.shape[0], 3, 3), np.float32)
    frame[:, 2] = cone_axis
    frame[:, 0], frame[:, 1] = orthonormal_basis(frame[:, 2])
    # {x - p} = centre -c, half extent h
    lo, hi = _rotated_box(frame, -c, h, margin)
    cos_t, sin_t = _cos_sin_min_angle(lo, hi)
    # widen the cone slightly: cone_cos is itself a rounded float32 cosine
    cos_b = np.clip(np.asarray(cone_cos, np.float32), -1, 1) - CONE_COS_WIDEN
    sin_b = np.sqrt(np.maximum(1 - cos_b * cos_b, 0))
    cos_ub = cos_t * cos_b
    cos_ub += sin_t * sin_b
    cos_ub += EMITTER_COS_EPS
    cos_ub[cos_t >= cos_b] = 1          # theta_min <= b (incl. whole sphere)
    np.clip(cos_ub, 0, 1, out=cos_ub)
    return cos_ub


def upper_bound_mg(kind: str, points: ShadingPoints, point_idx, bbox_min, bbox_max,
                   cone_axis=None, cone_cos=None) -> np.ndarray:
    """Upper bound of M*G over all lights of a node, for R pairs.

    kind: "omni", "oriented" or "directional".
    points: ShadingPoints; point_idx (R,) int (None: the R points in order).
    bbox_min, bbox_max (R,3): the node's box of light positions (of unit
        directions for directional lights), gathered for the pairs.
    cone_axis (R,3), cone_cos (R,): the node's cone of light normals
        (oriented only; None = whole sphere).

    Returns (R,3) float32 >= mg of every light of the node (per channel),
    inf where x lies inside or on the node's box (omni, oriented; 0 in a
    channel where the material is black). Error bound of a pair:
    ``luminance(bound * node_intensity)``.
    """
    if kind not in ("omni", "oriented", "directional"):
        raise ValueError(f"upper_bound_mg: unknown light kind {kind!r}")
    bbox_min = np.asarray(bbox_min, np.float32)
    bbox_max = np.asarray(bbox_max, np.float32)

    if kind == "directional":
        # box of unit directions, x at the origin
        lo, hi = bbox_min, bbox_max
    else:
        # box of vectors p - x (float32, monotone rounding: see module doc)
        x = take(points.position, point_idx)
        lo = bbox_min - x
        hi = bbox_max - x
    c = lo + hi
    c *= 0.5
    h = hi - lo
    h *= 0.5
    margin = np.abs(c)
    margin += h
    margin = margin.sum(axis=1)
    margin *= BOX_MARGIN

    # Material term (sec. 4.1): rho_d/pi + rho_s (n+2)/(2pi) cos_lobe_ub^n,
    # times the receiver cosine bound cos_ub(normal), each by the box trick.
    rlo, rhi = _rotated_box(take(points.frame_normal, point_idx), c, h, margin)
    cos_recv = _cos_ub(rlo, rhi)
    mat = take(points.diffuse, point_idx) * INV_PI
    glossy = take(points.glossy, point_idx)
    if glossy.any():
        # glossy lobe about the mirror direction r, only for glossy points
        if glossy.all():
            g, rows, cg, hg, mg = slice(None), point_idx, c, h, margin
        else:
            g = np.flatnonzero(glossy)
            rows = g if point_idx is None else np.take(point_idx, g)
            cg, hg, mg = np.take(c, g, axis=0), np.take(h, g, axis=0), np.take(margin, g)
        rlo, rhi = _rotated_box(take(points.frame_mirror, rows), cg, hg, mg)
        cos_lobe = _cos_ub(rlo, rhi)
        cos_lobe *= LOBE_INFLATE
        np.minimum(cos_lobe, 1, out=cos_lobe)
        n = take(points.exponent, rows)
        lobe = powf(cos_lobe, n)
        lobe *= (n + 2) * INV_2PI
        mat[g] += take(points.specular, rows) * lobe[:, None]
    mat *= cos_recv[:, None]

    if kind == "directional":
        # G = 1
        mat *= BOUND_INFLATE
        return mat

    # Geometric term: d_min^2 from x to the box (per axis gap max(lo, -hi, 0))
    gap = np.maximum(lo, -hi)
    np.maximum(gap, 0, out=gap)
    d2 = gap[:, 0] * gap[:, 0]
    d2 += gap[:, 1] * gap[:, 1]
    d2 += gap[:, 2] * gap[:, 2]
    inside = d2 <= 0
    g = np.divide(BOUND_INFLATE, d2, out=np.zeros_like(d2), where=~inside)
    if kind == "oriented" and cone_axis is not None:
        if cone_cos is None:
            raise ValueError("upper_bound_mg: cone_axis given without cone_cos")
        g *= emitter_cos_ub(c, h, margin, np.asarray(cone_axis, np.float32), cone_cos)
    mat_pos = mat > 0 if inside.any() else None
    mat *= g[:, None]
    if mat_pos is not None:
        # x inside the node's box: the bound is infinite (refine the node)
        mat[inside] = np.where(mat_pos[inside], np.float32(np.inf), np.float32(0))
    return mat
