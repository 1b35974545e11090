"""Shaft culling against a bounding-volume hierarchy over the triangles.

Haines & Wallace 1991, "Shaft culling for efficient ray-cast radiosity": the
shaft between a shading point and a light-tree node's box is the convex hull

    H = conv({a} u B),   a the apex (S,3), B = [box_min, box_max]

and the node is certainly fully visible from a when no triangle meets H.
``shafts_empty`` answers that question for S shafts at once, conservatively:
True only when no triangle can touch H; False may be returned for an empty
shaft (the test is a subset of the separating-axis test).

The apex may also be a box A = [apex, apex_max] (a block of shading
points): H = conv(A u B), Haines & Wallace's own box-to-box shaft. Its
planes join the same edge of A and of B where A sticks out of B on one of
the edge's two faces and B out of A on the other; the offsets d_e are
maxima over the 16 corners of A and B, the triangle-normal axis uses A's
centre and half extent, and everything below holds with "the 9 vertices"
read as "the 16 corners". A point apex is the box of zero size.

The hull H (a a point, B a box; Haines & Wallace sec. 3):
    H = AABB(a, B)  n  { x : n_e . x <= d_e  for the silhouette edges e }
the box faces facing away from a are faces of the shaft's AABB, the other
faces of H are the triangles (a, e) over the box's silhouette edges e as seen
from a: an edge is on the silhouette when exactly one of its two faces faces
a (face k- faces a iff a_k < lo_k, face k+ iff a_k > hi_k). A box has at most
6 silhouette edges; a inside the box (no face faces a) leaves H = B. The
plane of edge e (direction the axis e_j, a point P on it) has normal
n_e = e_j x (P - a), oriented into the edge's outward quadrant
(sign_k e_k + sign_l e_l), and offset d_e = max over the 9 vertices of H of
n_e . p: with d_e taken as that maximum the half-space contains H for *any*
rounded n_e, so rounding in the plane construction costs tightness only.

Separating axes tested (a subset of the full SAT set, hence conservative):
    BVH node box  : the 3 axes of the shaft's AABB, the <= 6 shaft planes.
    triangle      : the 3 AABB axes, the shaft planes, the triangle's normal
                    m (H projects to [min(m.a, m.c - |m|.h), max(...)], c, h
                    the box's centre and half extent).
An axis separates only with a gap larger than tol (below), so triangles the
shaft merely grazes count as intersecting.

Floating point (float32 throughout): every projection is a dot product of
unit-length (+-u) vectors with coordinates bounded by M (the largest absolute
coordinate of the scene and of the shaft); each is off by at most ~6 u M
(u = 2^-24), box centre/extent rounding adds ~4 u M. A gap counts only if it
exceeds

    tol = eps + TOL_REL * M,   TOL_REL = 4e-6 (~ 67 u),

which covers all these roundings with a wide margin. ``eps`` defaults to
EPS_REL (1e-6) times the scene's diagonal.

The shading point's own surface. The apex a given by the caller should be
the shading point moved off its surface, exactly as the shadow rays start:
    a = x + geo_normal * eps_x,  eps_x = shadow.point_offset(x, shadow.proof_offset(scene))
(about 1e-4 of the scene diagonal, about 100x the default eps + tol: with
lower bounds the renderer starts its rays there; the rays' own float-scaled
offset, shadow.shadow_offset, lies below tol, so no shaft from it would
ever be empty). Nothing is
ignored: the surface x lies on is then a plane at distance ``offset`` below
a, which the triangle-normal axis separates from every shaft to a box lying
above that plane (by more than tol); a box reaching down to the surface's
plane gives a non-empty shaft, which is conservative (and such a node has a
receiver-cosine lower bound of 0 anyway). An "ignore triangles near the
apex" rule was rejected: it is not conservative for a small triangle next to
x that does block, and useless for the large triangles x usually lies on
(their vertices are far from x).
Shadow rays (shadow.shadowed_mg) run from a towards the light and stop
eps_x + eps_y short of the light's distance from x; each such segment lies
within 3 E of H (E = shadow.offset_bound). A caller that wants the shaft test to cover those
rays exactly (geometry within 3 E of a light) passes the node box
inflated by 3 E (fullvisibility.FullVisibility does).

BVH (``TriangleBVH``): triangles sorted by the Morton code of their
centroids, LEAF_SIZE (4) consecutive triangles per leaf (the last leaf padded
with copies of its last triangle: a copy changes no answer), inner levels of
BRANCH (4) consecutive nodes built bottom-up, one numpy pass per level. The
tree is complete and implicit: the children of node i of level l + 1 are
nodes 4 i .. 4 i + 3 of level l (the last parent's missing children are empty
boxes, lo = +inf, hi = -inf, which no AABB test passes).

Traversal: batched depth-first. A stack holds chunks of (shaft, node) pairs
of one level; the chunk on top (at most BATCH pairs) is tested against the
node's 4 children at once (AABB axes first, the shaft planes only for the
children that pass them), surviving pairs are pushed as the next chunk, and
at level 0 the leaves' triangles are tested. A shaft that has met a triangle
is non-empty: its pairs are dropped when their chunks come up (early out).
"""

from __future__ import annotations

import numpy as np

LEAF_SIZE = 4           # triangles per leaf
BRANCH = 4              # children per inner node
BATCH = 8192            # (shaft, node) pairs per traversal step
TOL_REL = np.float32(4e-6)
EPS_REL = 1e-6
N_PLANES = 6            # silhouette planes of a point-box hull (<= 6)

_F32 = np.float32

# the 12 box edges: (axis j of the edge, the other axes k < l, sides sk, sl)
_EDGES = [(j, k, l, sk, sl)
          for j, (k, l) in ((0, (1, 2)), (1, (0, 2)), (2, (0, 1)))
          for sk in (0, 1) for sl in (0, 1)]


# ---------------------------------------------------------------------------
# BVH


def _morton3_30(p: np.ndarray) -> np.ndarray:
    """30-bit Morton codes (N,) uint32 of points (N,3) (10 bits per axis over
    their bounding box)."""
    lo = p.min(0)
    ext = np.maximum(p.max(0) - lo, 1e-30)
    q = np.clip(((p - lo) / ext * 1023.0).astype(np.int64), 0, 1023).astype(np.uint32)

    def spread(v):
        # 10 bits -> every third bit (Karras 2012, "Maximizing parallelism")
        v = (v * np.uint32(0x00010001)) & np.uint32(0xFF0000FF)
        v = (v * np.uint32(0x00000101)) & np.uint32(0x0F00F00F)
        v = (v * np.uint32(0x00000011)) & np.uint32(0xC30C30C3)
        v = (v * np.uint32(0x00000005)) & np.uint32(0x49249249)
        return v

    return (spread(q[:, 0]) << np.uint32(2)) | (spread(q[:, 1]) << np.uint32(1)) | spread(q[:, 2])


def _triangle_records(v: np.ndarray) -> np.ndarray:
    """(20, T) float32 records of triangles v (T,3,3) (TriangleBVH.tri)."""
    data = np.empty((20, v.shape[0]), np.float32)
    data[0:9] = v.reshape(-1, 9).T
    m = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]).astype(np.float64)
    length = np.linalg.norm(m, axis=1)
    # a degenerate triangle gets m = 0: its plane axis never separates
    m = np.where(length[:, None] > 0, m / np.maximum(length, 1e-300)[:, None], 0)
    m = m.astype(np.float32)
    data[9:12] = m.T
    proj = np.einsum("tk,tik->ti", m, v)                          # float32 m . v_i
    data[12] = proj.min(1)
    data[13] = proj.max(1)
    data[14:17] = v.min(axis=1).T
    data[17:20] = v.max(axis=1).T
    return np.ascontiguousarray(data)


class TriangleBVH:
    """Implicit 4-ary BVH over triangles.

    tri_vertices (T,3,3) float32 world-space corners.

    Attributes:
    n_triangles      T.
    tri_index (T',) int64: original triangle index of every sorted slot
                     (T' = n_leaves * LEAF_SIZE, padded with repeats).
    tri (20, T') float32: per slot, rows 0-8 the vertices v0x v0y v0z v1x ..
                     v2z, 9-11 the unit normal m, 12-13 the interval
                     [min, max] of m . v_i, 14-16 the AABB min, 17-19 max.
    level_lo, level_hi: lists (level 0 = leaves .. top = root) of (3, n_l)
                     float32 node boxes; levels below the top are padded to
                     BRANCH * n_{l+1} nodes with empty boxes.
    scene_abs        largest absolute coordinate (for the rounding tolerance).
    diagonal         diagonal of the scene's bounding box.
    """

    def __init__(self, tri_vertices: np.ndarray):
        tri = np.ascontiguousarray(tri_vertices, dtype=np.float32)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3):
            raise ValueError(f"TriangleBVH: tri_vertices must be (T,3,3), got {tri.shape}")
        if not np.all(np.isfinite(tri)):
            raise ValueError("TriangleBVH: non-finite vertex")
        t = tri.shape[0]
        self.n_triangles = t
        if t == 0:
            self.tri_index = np.zeros(0, np.int64)
            self.tri = np.zeros((20, 0), np.float32)
            self.level_lo, self.level_hi, self.level_children = [], [], []
            self.scene_abs = 0.0
            self.diagonal = 0.0
            return
        self.scene_abs = float(np.abs(tri).max())
        self.diagonal = float(np.linalg.norm(tri.reshape(-1, 3).max(0).astype(np.float64)
                                             - tri.reshape(-1, 3).min(0)))
        order = np.argsort(_morton3_30(tri.mean(axis=1, dtype=np.float64)), kind="stable")
        n_leaves = -(-t // LEAF_SIZE)
        slots = np.minimum(np.arange(n_leaves * LEAF_SIZE), t - 1)
        self.tri_index = order[slots]
        v = tri[self.tri_index]                                    # (T',3,3)
        self.tri = _triangle_records(v)

        # leaves: boxes of LEAF_SIZE slots; inner levels: BRANCH children
        lo = v.reshape(n_leaves, LEAF_SIZE * 3, 3).min(axis=1)
        hi = v.reshape(n_leaves, LEAF_SIZE * 3, 3).max(axis=1)
        levels_lo, levels_hi = [], []
        while True:
            n = lo.shape[0]
            if n == 1:
                levels_lo.append(np.ascontiguousarray(lo.T))
                levels_hi.append(np.ascontiguousarray(hi.T))
                break
            n_up = -(-n // BRANCH)
            pad = n_up * BRANCH - n
            if pad:
                lo = np.concatenate([lo, np.full((pad, 3), np.inf, np.float32)])
                hi = np.concatenate([hi, np.full((pad, 3), -np.inf, np.float32)])
            levels_lo.append(np.ascontiguousarray(lo.T))
            levels_hi.append(np.ascontiguousarray(hi.T))
            lo = lo.reshape(n_up, BRANCH, 3).min(axis=1)
            hi = hi.reshape(n_up, BRANCH, 3).max(axis=1)
        self.level_lo, self.level_hi = levels_lo, levels_hi
        # (n_{l+1}, BRANCH, 6) rows lo xyz, hi xyz of the children of each
        # node of level l + 1 (one gather per traversal step)
        self.level_children = [
            np.ascontiguousarray(np.concatenate([levels_lo[l].T, levels_hi[l].T], axis=1)
                                 .reshape(-1, BRANCH, 6))
            for l in range(len(levels_lo) - 1)]

    @property
    def depth(self) -> int:
        """Number of levels (1 for a single leaf, 0 when empty)."""
        return len(self.level_lo)


# ---------------------------------------------------------------------------
# shafts


class _Shafts:
    """Per-shaft data, cols (F, S) float32 (one row per quantity, gathered
    per pair): 0-2 AABB lo - tol, 3-5 AABB hi + tol, 6-29 planes
    (n_x, n_y, n_z, d + tol) x 6, 30-32 apex centre, 33-35 box centre,
    36-38 box half extent, 39 tol, 40-42 apex half extent (0 for a point).

    The apex is a point (apex_max None) or a box [apex, apex_max]: the shaft
    is then conv(A u B) of two boxes (Haines & Wallace's own box-to-box
    shaft), whose vertices are among the 16 corners of A and B."""

    F = 43

    def __init__(self, apex, box_min, box_max, eps, scene_abs, apex_max=None):
        alo = np.ascontiguousarray(apex, dtype=np.float32).reshape(-1, 3)
        ahi = alo if apex_max is None else np.ascontiguousarray(apex_max, dtype=np.float32).reshape(-1, 3)
        lo = np.ascontiguousarray(box_min, dtype=np.float32).reshape(-1, 3)
        hi = np.ascontiguousarray(box_max, dtype=np.float32).reshape(-1, 3)
        if not (alo.shape == ahi.shape == lo.shape == hi.shape):
            raise ValueError("shafts: apex, box_min, box_max must all be (S,3)")
        if apex_max is not None and np.any(ahi < alo):
            raise ValueError("shafts: apex_max < apex")
        s = alo.shape[0]
        rows = np.zeros((s, self.F), np.float32)
        rows[:, 0:3] = np.minimum(lo, alo)
        rows[:, 3:6] = np.maximum(hi, ahi)
        rows[:, 30:33] = (alo + ahi) * _F32(0.5)
        rows[:, 40:43] = (ahi - alo) * _F32(0.5)
        rows[:, 33:36] = (lo + hi) * _F32(0.5)
        rows[:, 36:39] = (hi - lo) * _F32(0.5)
        mag = np.maximum(np.abs(rows[:, 0:6]).max(axis=1), _F32(scene_abs))
        # the apex box's centre / half extent round like the node box's (~4 u M)
        rows[:, 39] = _F32(eps) + TOL_REL * mag
        planes = self._planes(alo, ahi, lo, hi)
        planes[:, :, 3] += rows[:, 39:40]          # d + tol
        rows[:, 0:3] -= rows[:, 39:40]             # AABB widened by tol
        rows[:, 3:6] += rows[:, 39:40]
        rows[:, 6:30] = planes.reshape(s, 24)
        self.cols = np.ascontiguousarray(rows.T)
        self.aabb = np.ascontiguousarray(rows[:, 0:6])
        self.planes = np.ascontiguousarray(rows[:, 6:30])
        self.n = s

    @staticmethod
    def _planes(alo, ahi, lo, hi):
        """(S, 6, 4) silhouette planes (n, d), null planes (0, 0) padding.

        Edge e (parallel to axis j, on side sk of axis k and sl of axis l)
        of the apex box A and the same edge of B span a plane parallel to
        e_j; it bounds the hull where A sticks out of B on one of the two
        sides and B out of A on the other (Haines & Wallace 1991; for a
        point apex: exactly one of the edge's faces faces it). The offset d
        is the maximum over the 16 corners of A and B, so the half-space
        holds the hull for any (rounded) normal."""
        s = alo.shape[0]
        # A sticks out of B on face k- / k+
        out = (alo < lo, ahi > hi)
        normals = np.zeros((s, 12, 3), np.float32)
        sil = np.zeros((s, 12), bool)
        sides = (lo, hi)
        asides = (alo, ahi)
        for e, (j, k, l, sk, sl) in enumerate(_EDGES):
            sil[:, e] = out[sk][:, k] ^ out[sl][:, l]
            # w = P - Q, P on B's edge, Q on A's (P_j - Q_j is irrelevant:
            # n is perpendicular to e_j)
            wk = sides[sk][:, k] - asides[sk][:, k]
            wl = sides[sl][:, l] - asides[sl][:, l]
            # n = e_j x w has components only along e_k, e_l: for the
            # right-handed triple (j, k, l) or (j, l, k) the sign alternates.
            # e_j x (wk e_k + wl e_l) = wk (e_j x e_k) + wl (e_j x e_l)
            sgn = 1.0 if (k - j) % 3 == 1 else -1.0     # e_j x e_k = sgn e_l, e_j x e_l = -sgn e_k
            nk = -sgn * wl
            nl = sgn * wk
            # orient into the edge's outward quadrant o = sign_k e_k + sign_l e_l
            ok = 1.0 if sk else -1.0
            ol = 1.0 if sl else -1.0
            flip = np.where(nk * ok + nl * ol < 0, -1.0, 1.0).astype(np.float32)
            normals[:, e, k] = nk * flip
            normals[:, e, l] = nl * flip
        length = np.sqrt(np.einsum("sek,sek->se", normals, normals))
        sil &= length > 0
        normals /= np.where(sil, length, 1)[:, :, None]
        normals[~sil] = 0
        # keep the (<= 6) silhouette planes first
        pick = np.argsort(~sil, axis=1, kind="stable")[:, :N_PLANES]
        n6 = np.take_along_axis(normals, pick[:, :, None], axis=1)      # (S,6,3)
        # d = max over the 16 corners of A and B of n . p (contains the hull for any n)
        d = np.full(n6.shape[:2], -np.inf, np.float32)
        point_apex = alo is ahi
        for c in range(8):
            sel = [(c >> 0) & 1, (c >> 1) & 1, (c >> 2) & 1]
            np.maximum(d, np.einsum("sek,sk->se", n6, np.where(sel, hi, lo)), out=d)
            if not point_apex or c == 0:
                np.maximum(d, np.einsum("sek,sk->se", n6, np.where(sel, ahi, alo)), out=d)
        out6 = np.empty((s, N_PLANES, 4), np.float32)
        out6[:, :, 0:3] = n6
        out6[:, :, 3] = d
        return out6


def _nodes_survive(sh, si, ni, children):
    """Pairs (shaft si (P,), node ni (P,) of level l + 1) against the node's
    BRANCH children (children (n_{l+1}, BRANCH, 6) boxes) -> (pair index
    (Q,), child slot (Q,) in 0..BRANCH-1) of the children that may meet the
    shaft."""
    box = np.take(children, ni, axis=0)                          # (P, B, 6)
    aabb = np.take(sh.aabb, si, axis=0)                          # (P, 6)
    # AABB axes: disjoint if child_lo > shaft_hi + tol or child_hi < shaft_lo - tol
    keep = None
    for k in range(3):
        c = box[:, :, k] <= aabb[:, 3 + k:4 + k]
        c &= box[:, :, 3 + k] >= aabb[:, k:k + 1]
        keep = c if keep is None else (keep & c)
    pi, bi = np.nonzero(keep)
    if pi.size == 0:
        return pi, bi
    cb = box[pi, bi]                                             # (Q, 6)
    pl = np.take(sh.planes, np.take(si, pi), axis=0)             # (Q, 24)
    culled = None
    for p in range(N_PLANES):
        base = 4 * p
        # min over the box of n . x = sum_k min(n_k lo_k, n_k hi_k) > d + tol
        acc = None
        for k in range(3):
            nk = pl[:, base + k]
            t = np.minimum(nk * cb[:, k], nk * cb[:, 3 + k])
            acc = t if acc is None else (acc + t)
        c = acc > pl[:, base + 3]
        culled = c if culled is None else (culled | c)
    live = np.flatnonzero(~culled)
    return np.take(pi, live), np.take(bi, live)


def _triangles_separated(cols, si, tv):
    """Shafts si (P,) (columns cols of _Shafts) vs triangles tv (20, P)
    (BVH.tri layout, one per pair) -> (P,) bool: the triangle certainly
    misses the shaft."""
    sep = None
    for k in range(3):
        c = tv[14 + k] > np.take(cols[3 + k], si)
        c |= tv[17 + k] < np.take(cols[k], si)
        sep = c if sep is None else (sep | c)
    live = np.flatnonzero(~sep)
    if live.size == 0:
        return sep
    sl = np.take(si, live)
    tvl = np.take(tv, live, axis=1)
    sep_l = None
    for p in range(N_PLANES):
        base = 6 + 4 * p
        n0, n1, n2, lim = (np.take(cols[base + i], sl) for i in range(4))
        # every vertex beyond the plane (lim = d + tol)
        ok = n0 * tvl[0] + n1 * tvl[1] + n2 * tvl[2] > lim
        ok &= n0 * tvl[3] + n1 * tvl[4] + n2 * tvl[5] > lim
        ok &= n0 * tvl[6] + n1 * tvl[7] + n2 * tvl[8] > lim
        sep_l = ok if sep_l is None else (sep_l | ok)
    # the triangle's normal m: H projects to [min(m.a, m.c - |m|.h), max(...)]
    # (the apex box: m.a -+ |m|.h_a; h_a = 0 for a point apex)
    m0, m1, m2 = tvl[9], tvl[10], tvl[11]
    g = [np.take(cols[30 + i], sl) for i in range(13)]
    a0, a1, a2 = np.abs(m0), np.abs(m1), np.abs(m2)
    pa = m0 * g[0] + m1 * g[1] + m2 * g[2]
    pah = a0 * g[10] + a1 * g[11] + a2 * g[12]
    pc = m0 * g[3] + m1 * g[4] + m2 * g[5]
    ph = a0 * g[6] + a1 * g[7] + a2 * g[8]
    tol = g[9]
    sep_l |= tvl[12] > np.maximum(pa + pah, pc + ph) + tol
    sep_l |= tvl[13] < np.minimum(pa - pah, pc - ph) - tol
    sep[live] = sep_l
    return sep


def _default_eps(bvh_or_scale) -> float:
    return EPS_REL * float(bvh_or_scale)


def shafts_empty(bvh: TriangleBVH, apex, box_min, box_max, eps: float | None = None,
                 stats: dict | None = None, apex_max=None) -> np.ndarray:
    """Conservative shaft emptiness test for S shafts.

    bvh: TriangleBVH of the scene's triangles.
    apex (S,3): the shafts' apexes, the shading points moved off their
        surface along the geometric normal (x + geo_normal * offset, as the
        shadow rays start; see the module docstring).
    box_min, box_max (S,3): the boxes (light-tree node bounds).
    eps: triangles within eps of the shaft count as intersecting; None =
        EPS_REL * bvh.diagonal. The rounding tolerance TOL_REL * M is added.
    stats: optional dict, receives "pairs_node" and "pairs_triangle" (pairs
        tested).
    apex_max (S,3): optional; the apexes are then boxes [apex, apex_max]
        (e.g. of a block of shading points) and the shaft is the hull of the
        two boxes: empty proves every shaft from a point of the apex box.

    Returns (S,) bool: True only if no triangle touches, crosses or lies in
    conv({apex} u box) (within eps).
    """
    if eps is None:
        eps = _default_eps(bvh.diagonal)
    sh = _Shafts(apex, box_min, box_max, eps, bvh.scene_abs, apex_max)
    s = sh.n
    empty = np.ones(s, bool)
    if s == 0 or bvh.n_triangles == 0:
        return empty
    cols = sh.cols
    top = bvh.depth - 1
    n_node = 0
    n_tri = 0
    stack = [(top, np.arange(s, dtype=np.int64), np.zeros(s, np.int64))]
    lanes_l = np.arange(LEAF_SIZE, dtype=np.int64)
    while stack:
        level, si, ni = stack.pop()
        if si.size > BATCH:
            stack.append((level, si[BATCH:], ni[BATCH:]))
            si, ni = si[:BATCH], ni[:BATCH]
        live = np.take(empty, si)
        if not live.all():
            si, ni = si[live], ni[live]
            if si.size == 0:
                continue
        if level == 0:
            # leaf: its LEAF_SIZE triangle slots
            slot = (ni[:, None] * LEAF_SIZE + lanes_l).ravel()
            sr = np.repeat(si, LEAF_SIZE)
            n_tri += slot.size
            hit = ~_triangles_separated(cols, sr, np.take(bvh.tri, slot, axis=1))
            if hit.any():
                empty[sr[hit]] = False
            continue
        n_node += si.size * BRANCH
        with np.errstate(invalid="ignore"):
            pi, bi = _nodes_survive(sh, si, ni, bvh.level_children[level - 1])
        if pi.size:
            stack.append((level - 1, np.take(si, pi), np.take(ni, pi) * BRANCH + bi))
    if stats is not None:
        stats["pairs_node"] = stats.get("pairs_node", 0) + n_node
        stats["pairs_triangle"] = stats.get("pairs_triangle", 0) + n_tri
    return empty


def shaft_triangle_separated(apex, box_min, box_max, tri_vertices, eps: float = 0.0,
                             scene_abs: float | None = None, apex_max=None) -> np.ndarray:
    """The leaf test of shafts_empty for R (shaft, triangle) pairs.

    apex, box_min, box_max (R,3), tri_vertices (R,3,3); eps as in
    shafts_empty (default 0: only the rounding tolerance); scene_abs the
    coordinate magnitude used for the tolerance (None: of these triangles);
    apex_max as in shafts_empty (box apexes).
    Returns (R,) bool: True only if the triangle certainly misses the hull.
    """
    tri = np.ascontiguousarray(tri_vertices, dtype=np.float32).reshape(-1, 3, 3)
    if tri.shape[0] == 0:
        return np.zeros(0, bool)
    if scene_abs is None:
        scene_abs = float(np.abs(tri).max())
    data = _triangle_records(tri)
    sh = _Shafts(apex, box_min, box_max, eps, scene_abs, apex_max)
    return _triangles_separated(sh.cols, np.arange(sh.n), data)
