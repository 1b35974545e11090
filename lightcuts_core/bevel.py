"""The Bevel shader node's normal (Cycles 5.0.1 kernel/svm/bevel.h,
svm_bevel): the normals of the object's own surface near the point,
averaged with the weights of a disk sampling.

Per sample Cycles picks a projection axis of the frame (Ng, T, B) =
(sd->Ng, make_orthonormals(sd->Ng)) with probability 1/2, 1/4, 1/4, a
radius on the disk about it from the cubic profile (Christensen's "planar
cubic BSSRDF"),

    pdf(r) = 10 (R - r)^3 / (pi R^5),   r < R,

(its CDF 10x^2 - 20x^3 + 15x^4 - 4x^5, x = r / R, inverted by Newton's
method: svm_bevel_cubic_quintic_root_find), an angle phi = 2 pi xi, and
traces the ray P + h N_axis + r (cos phi T_axis + sin phi B_axis) along
-N_axis over (0, 2h), h = sqrt(R^2 - r^2), against the same object only
(scene_intersect_local). Each hit adds w N_hit (its smooth normal, or the
face's), with the power-heuristic MIS weight over the three axes and the
profile's ratio at the hit's true distance,

    w = pdf_N / (pdf_N^2 + pdf_T^2 + pdf_B^2) * pdf(|P_hit - P|) / pdf(r),
    pdf_X = pick_X |X . Ng_hit|;

the node returns normalize(sum) (sd->N where nothing was hit), negated on
a backfacing hit (Kulla et al. 2013, "BSSRDF Importance Sampling").
Cycles keeps at most LOCAL_MAX_HITS = 4 hits per ray, a random subset
weighted num_hits / 4: in expectation every hit once, which is what is
summed here.

As ambient_occlusion.py, the node's Samples are drawn stratified (a Latin
hypercube of the node's Samples points on the unit square, the jitter and
the permutation hashed from the point's position: a point gets the same
value however its hits are batched) and every point's rays go to Embree in
one batch per round; a round continues each ray past its hit (another
object's, or the same object's) up to MAX_ROUNDS hits.
"""

from __future__ import annotations

import math

import numpy as np

from . import hash as _hash
from .ambient_occlusion import make_orthonormals

MAX_ROUNDS = 8          # hits followed along one bevel ray (Cycles keeps 4 of the same object's, weighted)
RAY_CHUNK = 1 << 20     # bevel rays per batch (bounds the (R,3) temporaries)


def cubic_pdf(radius: np.ndarray, r: np.ndarray) -> np.ndarray:
    """svm_bevel_cubic_eval: 10 (R - r)^3 / (pi R^5) for r < R, else 0."""
    radius = np.asarray(radius, np.float64)
    f = np.maximum(radius - r, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        pdf = 10.0 * f ** 3 / (radius ** 5 * math.pi)                            # 10 (R - r)^3 / (pi R^5)
    return np.where(r < radius, pdf, 0.0)


def cubic_sample(radius: np.ndarray, xi: np.ndarray) -> tuple:
    """(r, h) of svm_bevel_cubic_sample: x solving 10x^2 - 20x^3 + 15x^4 -
    4x^5 = xi by Newton's method from x = 0.25 (at most 10 steps, stopping
    where |f| < 1e-6 or f' = 0, x clamped to [0, 1]), r = x R, h =
    sqrt(R^2 - r^2)."""
    xi = np.asarray(xi, np.float32)
    x = np.full(xi.shape, 0.25, np.float32)
    active = np.ones(xi.shape, bool)
    for _ in range(10):
        x2 = x * x
        nx = 1.0 - x
        f = 10.0 * x2 - 20.0 * x2 * x + 15.0 * x2 * x2 - 4.0 * x2 * x2 * x - xi
        df = 20.0 * (x * nx) * (nx * nx)
        active &= ~((np.abs(f) < 1e-6) | (df == 0.0))
        if not active.any():
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(active, np.clip(x - f / df, 0.0, 1.0), x)                # x - f / f'
    radius = np.asarray(radius, np.float32)
    r = x * radius
    return r, np.sqrt(np.maximum(radius * radius - r * r, 0.0))                  # h^2 + r^2 = R^2


def stratified_square(position: np.ndarray, samples: int) -> tuple:
    """(u, v) (P, n) in [0, 1): a Latin hypercube of n = samples points
    per point, u_i = (i + xi1) / n, v_i = (pi(i) + xi2) / n, the jitters
    and the permutation pi hashed from the position's float bits and i."""
    p = position.shape[0]
    n = max(int(samples), 1)
    key = _hash.hash_uint(*(_hash._bits(position[:, c]) for c in range(3)))         # (P,) per point
    i = np.arange(n, dtype=np.uint32)
    h1 = _hash.hash_uint(np.repeat(key, n), np.tile(i, p)).reshape(p, n)
    h2 = _hash.hash_uint(h1.ravel(), np.tile(i, p)).reshape(p, n)
    h3 = _hash.hash_uint(h2.ravel(), np.tile(i, p)).reshape(p, n)
    perm = np.argsort(h3, axis=1)                                                     # pi, per point
    u = (i[None, :] + h1 / 4294967296.0) / n                                          # (i + xi1) / n
    v = (perm + h2 / 4294967296.0) / n                                                # (pi(i) + xi2) / n
    return u, v


def _frames(ng: np.ndarray, u: np.ndarray) -> tuple:
    """The sample's axes N, T, B (each (P,n,3)), pick pdfs (P,n,3) and the
    rescaled u (P,n): u < 1/2 the frame of Ng (pick 1/2, 1/4, 1/4; u = 2u),
    u < 3/4 N and T swapped (u = 4 (u - 1/2)), else N and B (u = 4 (u - 3/4))."""
    t, b = (a.astype(np.float32) for a in make_orthonormals(ng.astype(np.float64)))
    choice = np.where(u < 0.5, 0, np.where(u < 0.75, 1, 2))[..., None]               # (P,n,1)
    g, t, b = ng[:, None, :], t[:, None, :], b[:, None, :]
    axis_n = np.where(choice == 0, g, np.where(choice == 1, t, b))                    # (the swapped N)
    axis_t = np.where(choice == 1, g, t)
    axis_b = np.where(choice == 2, g, b)
    picks = np.array([[0.5, 0.25, 0.25], [0.25, 0.5, 0.25], [0.25, 0.25, 0.5]], np.float32)[choice[..., 0]]
    u2 = np.where(u < 0.5, 2.0 * u, np.where(u < 0.75, (u - 0.5) * 4.0, (u - 0.75) * 4.0))
    return (axis_n, axis_t, axis_b), picks, u2


def bevel_normal(occluder, tri: np.ndarray, position: np.ndarray, normal: np.ndarray, geo_normal: np.ndarray,
                 back: np.ndarray, radius: np.ndarray, samples: int) -> np.ndarray:
    """(P,3) float32 the Bevel's normal at P points (module docstring).
    occluder: ambient_occlusion.Occluder whose tracer has ``intersect`` and
    which carries the scene's tri_normals (T,3,3) and tri_object (T,) (None:
    one object); tri (P,) the points' triangles; normal, geo_normal (P,3)
    Cycles' sd->N and sd->Ng (on the viewer's side); back (P,) backfacing;
    radius (P,). sd->N where radius <= 0 or samples < 1 or nothing is hit."""
    n_pts = position.shape[0]
    out = np.asarray(normal, np.float64).copy()
    radius = np.broadcast_to(np.asarray(radius, np.float64), (n_pts,))
    live = np.flatnonzero((radius > 0) & np.isfinite(radius))
    if samples < 1 or live.size == 0:
        return out.astype(np.float32)
    k = int(samples)
    tri_object = getattr(occluder, "tri_object", None)
    tri_normals = occluder.tri_normals
    tri_vertices = occluder.tri_vertices
    per = max(RAY_CHUNK // k, 1)
    for a in range(0, live.size, per):
        rows = live[a:a + per]
        p = rows.size
        pos = np.asarray(position[rows], np.float32)
        ng = np.asarray(geo_normal[rows], np.float64)
        ng /= np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-30)
        rad = radius[rows][:, None].astype(np.float32)                                # (p,1)
        u, v = stratified_square(pos, k)
        axes, picks, u = _frames(ng.astype(np.float32), u.astype(np.float32))
        phi = np.float32(2.0 * math.pi) * u
        disk_r, h = cubic_sample(rad, v)                                              # (p,n)
        axis_n, axis_t, axis_b = axes
        disk_p = disk_r[..., None] * (np.cos(phi)[..., None] * axis_t + np.sin(phi)[..., None] * axis_b)
        origin = pos[:, None, :] + axis_n * h[..., None] + disk_p                      # P + h N + disk_P
        direction = -axis_n                                                           # -N
        own = None if tri_object is None else np.asarray(tri_object)[tri[rows]]
        summed = _sum_hits(occluder.tracer, tri_vertices, tri_normals, tri_object, own,
                           origin.reshape(-1, 3), direction.reshape(-1, 3), (2.0 * h).reshape(-1),
                           np.stack(axes, axis=2).reshape(-1, 3, 3), picks.reshape(-1, 3), np.repeat(pos, k, axis=0),
                           np.broadcast_to(rad, (p, k)).reshape(-1), disk_r.reshape(-1))
        sum_n = summed.reshape(p, k, 3).sum(axis=1)
        length = np.linalg.norm(sum_n, axis=1)
        hit = length > 0
        nrm = np.where(hit[:, None], sum_n / np.maximum(length, 1e-300)[:, None], 0.0)   # safe_normalize
        nrm = np.where(back[rows][:, None], -nrm, nrm)                                # backfacing: -N
        out[rows] = np.where(hit[:, None], nrm, out[rows])
    return out.astype(np.float32)


def _sum_hits(tracer, tri_vertices, tri_normals, tri_object, own, origin, direction, tmax, axes, picks, centre,
              radius, disk_r) -> np.ndarray:
    """(R,3) sum of w N_hit over the hits of the own object (own (P,) its
    index per point, R = P x n rays point-major; None: every triangle) of R
    rays within (0, tmax), each ray continued past its hits for MAX_ROUNDS
    hits."""
    r_count = origin.shape[0]
    own = None if own is None else np.repeat(own, r_count // own.shape[0])
    total = np.zeros((r_count, 3))
    disk_pdf = cubic_pdf(radius, disk_r)
    # the rays in flight, compacted each round: index, origin, direction, length left
    idx = np.arange(r_count)
    org = np.ascontiguousarray(origin, np.float32)
    dirn = np.ascontiguousarray(direction, np.float32)
    left = np.asarray(tmax, np.float32).copy()
    radius = np.asarray(radius, np.float32)
    centre = np.asarray(centre, np.float32)
    for _ in range(MAX_ROUNDS):
        if idx.size == 0:
            break
        hits = tracer.intersect(org, dirn)
        t = np.asarray(hits.t, np.float32)
        ok = (hits.tri >= 0) & (t < left)                                              # (misses: t = inf)
        idx, t, tri, org, dirn, left = idx[ok], t[ok], np.asarray(hits.tri)[ok], org[ok], dirn[ok], left[ok]
        u, v = np.asarray(hits.u, np.float32)[ok], np.asarray(hits.v, np.float32)[ok]
        hit_p = org + dirn * t[:, None]
        mine = np.ones(idx.size, bool) if own is None else np.asarray(tri_object)[tri] == own[idx]
        if mine.any():
            m, tm = idx[mine], tri[mine]
            corners = np.asarray(tri_vertices, np.float32)[tm]
            hit_ng = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
            hit_ng /= np.maximum(np.linalg.norm(hit_ng, axis=1, keepdims=True), 1e-30)
            cn = np.asarray(tri_normals, np.float32)[tm]
            um, vm = u[mine][:, None], v[mine][:, None]
            nrm = (1.0 - um - vm) * cn[:, 0] + um * cn[:, 1] + vm * cn[:, 2]          # the smooth normal
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
            pdfs = picks[m] * np.abs(np.einsum("rkj,rj->rk", axes[m], hit_ng))          # pick_X |X . Ng_hit|
            w = pdfs[:, 0] / np.maximum((pdfs * pdfs).sum(axis=1), np.float32(1e-30))    # pdf_N / sum pdf_X^2
            dist = np.linalg.norm(hit_p[mine] - centre[m], axis=1)                      # |P_hit - P|
            with np.errstate(divide="ignore", invalid="ignore"):
                w = w * np.where(disk_pdf[m] > 0, cubic_pdf(radius[m], dist) / disk_pdf[m], 0.0)
            total[m] += w[:, None] * nrm                                                # (a ray once per round)
        # past the hit (another object's, or the next of the same object's)
        step = np.maximum(np.float32(1e-6), np.float32(1e-5) * radius[idx])
        org = np.ascontiguousarray(hit_p + dirn * step[:, None], np.float32)
        left = left - t - step
    return total
