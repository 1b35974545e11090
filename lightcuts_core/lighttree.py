"""Light tree: binary agglomerative clustering of one light group.

Walter et al. 2005, "Lightcuts: a scalable approach to illumination", sec. 4.1:
clusters are merged greedily by the cluster metric

    I_C * (a_C^2 + c^2 * (1 - cos b_C)^2)

with I_C the cluster's total intensity (here its Rec. 709 luminance), a_C the
diagonal of its bounding box, b_C the half-angle of its bounding cone of
normals and c the scene diagonal for oriented lights (0 for omni and
directional lights; directional lights cluster by direction, points on the
unit sphere).

The exact greedy build is O(N^2) or worse; here the tree is built the
locally-ordered way (Walter et al. 2008, "Fast agglomerative clustering for
rendering"; Meister & Bittner 2018, "Parallel Locally-Ordered Clustering for
Bounding Volume Hierarchy Construction", PLOC): lights are sorted along a 3D
Morton curve, then every iteration each cluster finds its nearest neighbour
(smallest merged metric) among the R clusters on either side in the ordered
array, mutual nearest neighbours merge, the array is compacted (order kept)
and the loop repeats until one cluster is left. Every step is a numpy pass
over the whole array; only the iterations (tens to ~100) and the R offsets
are Python loops. Two refinements keep the result close to the exact greedy
build: a mutual pair merges only if its metric is at most the median of the
clusters' nearest-neighbour metrics (cheap merges first, as in the greedy
order), and once at most 256 clusters are left every pair is a candidate.
The Morton cube is offset from the lights' bounds so that its split planes
do not fall on the symmetry planes of regular layouts.

Node numbering: nodes are created leaves first (leaf i holds light i), then
merge batch by merge batch; at the end the ids are reversed, so the root is
node 0 and every parent has a smaller id than its children. Leaves are the
last N nodes (leaf of light i is node K - 1 - i).

Representatives (Walter et al. 2005, sec. 4.1): at each merge the parent
takes the left child's representative with probability
I_left / (I_left + I_right) (luminance), drawn from
numpy.random.default_rng(seed), so exactly one child shares the parent's
representative and the tree is deterministic for a given seed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .cancel import check as check_cancel
from .scene import LIGHT_KINDS
from .shading import LUMINANCE64

__all__ = ["LightTree", "build_light_tree", "tree_metric"]

# Rec. 709 luminance weights (same as lightcuts_core.shading.LUMINANCE).


# Half-width R of the PLOC search window (Meister & Bittner 2018, sec. 4:
# R = 8..16 gives trees close to the exact greedy build).
DEFAULT_RADIUS = 12

# Below this many clusters every pair is a candidate (an (m, m) pass).
DEFAULT_FULL_SEARCH = 256

# Each iteration only mutual pairs whose metric is at most this quantile of
# the clusters' nearest-neighbour metrics merge: expensive merges wait until
# the cheap ones around them are done, closer to the greedy order (a cluster
# whose best partner is outside the window would otherwise merge with a
# worse one; the globally cheapest pair always qualifies, so it progresses).
DEFAULT_MERGE_QUANTILE = 0.5

# Weight given to a light whose intensity is all zero, so merging still works.
_ZERO_WEIGHT = 1e-30

# Angle (radians) added to every merged cone before it is stored, to absorb
# round-off of the float32 axis; the float32 cosine is also rounded down.
_CONE_MARGIN = 1e-6


@dataclasses.dataclass
class LightTree:
    """Binary light tree of one light group; K = 2N - 1 nodes, root = node 0.

    Fields (K nodes, N lights):
    - kind: "omni", "oriented" or "directional".
    - n_lights: N.
    - node_bbox_min, node_bbox_max (K,3) float32: bounds of the light
      positions (unit directions for directional lights). A parent's box
      contains its children's boxes exactly.
    - node_cone_axis (K,3) float32, node_cone_cos (K,) float32: bounding cone
      of the normals (oriented trees); cos of the half angle, -1 = whole
      sphere. Omni and directional trees: axis (0,0,1), cos -1.
    - node_intensity (K,3) float32: summed RGB intensity (irradiance for
      directional lights).
    - node_rep (K,) int32: representative light (index into the group).
    - node_left, node_right (K,) int32: children, -1 at a leaf.
    - node_light (K,) int32: the light of a leaf, -1 at an internal node.

    Parents have smaller ids than their children. An empty group (N = 0) has
    K = 0 and every array of length 0.
    """

    kind: str
    n_lights: int
    node_bbox_min: np.ndarray
    node_bbox_max: np.ndarray
    node_cone_axis: np.ndarray
    node_cone_cos: np.ndarray
    node_intensity: np.ndarray
    node_rep: np.ndarray
    node_left: np.ndarray
    node_right: np.ndarray
    node_light: np.ndarray

    @property
    def n_nodes(self) -> int:
        """K = 2N - 1 (0 for an empty tree)."""
        return int(self.node_rep.shape[0])

    @property
    def node_luminance(self) -> np.ndarray:
        """(K,) float64 Rec. 709 luminance of node_intensity."""
        return self.node_intensity.astype(np.float64) @ LUMINANCE64

    @property
    def node_is_leaf(self) -> np.ndarray:
        """(K,) bool."""
        return self.node_left < 0

    @property
    def root(self) -> int:
        """Root node id (0), or -1 for an empty tree."""
        return 0 if self.n_nodes else -1


# --------------------------------------------------------------------------
# Geometry helpers (vectorised)


# Placement of the lights' bounding box inside the Morton cube, per axis (as
# a fraction of the cube's side): irrational-ish offsets so that the cube's
# split planes do not fall on the symmetry planes of regular layouts (a light
# at the centre of a room would otherwise be cut by the top-level plane, its
# halves far apart in Morton order).
_MORTON_SIDE = 1.25
_MORTON_OFFSET = np.array([0.0854, 0.1382, 0.0729])


def _morton3_30(position: np.ndarray) -> np.ndarray:
    """(N,3) float -> (N,) uint32 30-bit Morton codes of the positions
    quantised to 1024^3 cells of a cube enclosing their bounding box (a cube,
    so that flat or thin layouts keep their proximity)."""
    p = np.asarray(position, dtype=np.float64)
    lo = p.min(axis=0)
    side = float((p.max(axis=0) - lo).max()) * _MORTON_SIDE
    side = side if side > 0 else 1.0
    origin = lo - _MORTON_OFFSET * side
    q = np.clip(((p - origin) / side * 1024.0).astype(np.int64), 0, 1023).astype(np.uint32)

    def spread(v):  # 10 bits -> every third bit of 30
        v = (v | (v << 16)) & np.uint32(0x030000FF)
        v = (v | (v << 8)) & np.uint32(0x0300F00F)
        v = (v | (v << 4)) & np.uint32(0x030C30C3)
        v = (v | (v << 2)) & np.uint32(0x09249249)
        return v

    return (spread(q[:, 0]) << 2) | (spread(q[:, 1]) << 1) | spread(q[:, 2])


def _pair_hash(id_a: np.ndarray, id_b: np.ndarray) -> np.ndarray:
    """Symmetric pseudo-random uint64 of a pair of node ids (splitmix64), a
    tie-break so that equal metrics still give a strict order on pairs."""
    lo = np.minimum(id_a, id_b).astype(np.uint64)
    hi = np.maximum(id_a, id_b).astype(np.uint64)
    with np.errstate(over="ignore"):
        z = (lo << np.uint64(32)) ^ hi
        z = z + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return z


def _any_perpendicular(a: np.ndarray) -> np.ndarray:
    """(M,3) unit -> (M,3) unit vectors perpendicular to a."""
    # cross with the basis axis least aligned with a
    axis = np.zeros_like(a)
    axis[np.arange(a.shape[0]), np.argmin(np.abs(a), axis=1)] = 1.0
    p = np.cross(a, axis)
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def _cone_union_angle_soa(a1, t1, a2, t2):
    """Half-angle (...) of the union of cones (a1 (3,...), t1 (...)) and
    (a2 (3,...), t2 (...)); pi for the whole sphere. Used only for the metric
    (the stored cones come from _cone_union), so arccos of the dot product
    is accurate enough."""
    alpha = np.arccos(np.clip(a1[0] * a2[0] + a1[1] * a2[1] + a1[2] * a2[2], -1.0, 1.0))
    t = 0.5 * (alpha + t1 + t2)
    t = np.where(alpha + t2 <= t1, t1, t)  # cone 2 inside cone 1
    t = np.where(alpha + t1 <= t2, t2, t)  # cone 1 inside cone 2
    return np.minimum(t, np.pi)


def _pair_metric(min1, max1, w1, min2, max2, w2, ax1, t1, ax2, t2, c2):
    """Metric of merging clusters 1 and 2 (broadcasting over the trailing
    axes): boxes (3, ...) float32, weights (...) float64, cone axes (3, ...)
    and half-angles (...) or None (omni / directional), c2 = c^2."""
    e = np.maximum(max1, max2)
    e -= np.minimum(min1, min2)
    e *= e
    a2 = e[0] + e[1] + e[2]  # a_C^2, squared diagonal of the merged box
    w = w1 + w2  # I_C
    if ax1 is None or c2 == 0.0:
        return w * a2  # Walter et al. 2005, sec. 4.1 with c = 0: I_C a_C^2
    b = _cone_union_angle_soa(ax1, t1, ax2, t2)  # b_C
    # Walter et al. 2005, sec. 4.1: I_C (a_C^2 + c^2 (1 - cos b_C)^2)
    return w * (a2 + c2 * (1.0 - np.cos(b)) ** 2)


def _update_nearest(best, nn, d, other, a_id, self_slice):
    """Offer candidate neighbours to clusters, in place.

    best (M',) current smallest metric, nn (M',) its neighbour slot (views
    into the full arrays); d (M',) metric of merging with slot other (M',).
    Ties in the metric are broken by a symmetric hash of the pair's node ids,
    so (metric, hash) is a strict order on pairs and the pair with the
    globally smallest key is always a mutual nearest-neighbour pair."""
    better = d < best
    tie = d == best
    if np.any(tie):
        t = np.nonzero(tie)[0]
        own = a_id[self_slice][t]
        has = nn[t] >= 0
        h_new = _pair_hash(own, a_id[other[t]])
        h_old = _pair_hash(own, a_id[np.maximum(nn[t], 0)])
        better[t] = ~has | (h_new < h_old)
    best[better] = d[better]
    nn[better] = other[better]


def _cone_union(a1, t1, a2, t2):
    """Bounding cone of two cones, vectorised.

    a1, a2 (M,3) float64 unit axes, t1, t2 (M,) float64 half-angles.
    Returns axis (M,3) float64 unit, half-angle (M,) float64 in [0, pi].
    If alpha + t2 <= t1 the union is cone 1, if alpha + t1 <= t2 cone 2, else
    the half-angle is t = (alpha + t1 + t2) / 2 (whole sphere if t >= pi) and
    the axis is a1 rotated towards a2 by t - t1.
    """
    cos_alpha = np.einsum("ij,ij->i", a1, a2)
    sin_alpha = np.linalg.norm(np.cross(a1, a2), axis=1)
    alpha = np.arctan2(sin_alpha, cos_alpha)
    inside1 = alpha + t2 <= t1
    inside2 = ~inside1 & (alpha + t1 <= t2)
    t = 0.5 * (alpha + t1 + t2)
    sphere = ~inside1 & ~inside2 & (t >= np.pi)
    rotate = ~inside1 & ~inside2 & ~sphere

    axis = a1.copy()
    angle = t1.copy()
    axis[inside2] = a2[inside2]
    angle[inside2] = t2[inside2]
    angle[sphere] = np.pi
    if np.any(rotate):
        r1, r2 = a1[rotate], a2[rotate]
        ca = cos_alpha[rotate]
        # unit vector in the plane of a1, a2, perpendicular to a1, towards a2
        perp = r2 - ca[:, None] * r1
        norm = np.linalg.norm(perp, axis=1)
        degenerate = norm < 1e-12  # alpha ~ pi: any perpendicular will do
        safe = np.where(degenerate, 1.0, norm)
        perp = perp / safe[:, None]
        if np.any(degenerate):
            perp[degenerate] = _any_perpendicular(r1[degenerate])
        phi = (t[rotate] - t1[rotate])[:, None]
        new_axis = np.cos(phi) * r1 + np.sin(phi) * perp
        new_axis /= np.linalg.norm(new_axis, axis=1, keepdims=True)
        axis[rotate] = new_axis
        angle[rotate] = t[rotate]
    return axis, angle


def _cone_cos_float32(angle: np.ndarray) -> np.ndarray:
    """Half-angle (float64) -> float32 cosine rounded towards -1, so that
    acos(stored cos) >= the angle (the stored cone stays conservative)."""
    a = np.minimum(angle + _CONE_MARGIN, np.pi)
    c64 = np.cos(a)
    c32 = c64.astype(np.float32)
    c32 = np.where(c32.astype(np.float64) > c64, np.nextafter(c32, np.float32(-2)), c32)
    c32 = np.where(a >= np.pi, np.float32(-1), c32)
    return np.maximum(c32, np.float32(-1)).astype(np.float32)


def _metric(weight, extent, cone_angle, c):
    """Walter et al. 2005, sec. 4.1: I_C (a_C^2 + c^2 (1 - cos b_C)^2).

    weight (M,) luminance I_C, extent (M,3) box size (a_C^2 = |extent|^2),
    cone_angle (M,) b_C or None (omni / directional, c = 0)."""
    a2 = np.einsum("ij,ij->i", extent, extent)
    if cone_angle is None or c == 0.0:
        return weight * a2
    return weight * (a2 + (c * c) * (1.0 - np.cos(cone_angle)) ** 2)


def tree_metric(tree: LightTree, scene_diagonal: float = 1.0) -> np.ndarray:
    """(K,) float64 Walter metric of every node of a built tree (0 at the
    leaves of point lights); a quality measure of the clustering."""
    extent = (tree.node_bbox_max.astype(np.float64) - tree.node_bbox_min.astype(np.float64))
    weight = tree.node_luminance
    if tree.kind == "oriented":
        angle = np.arccos(np.clip(tree.node_cone_cos.astype(np.float64), -1.0, 1.0))
        return _metric(weight, extent, angle, float(scene_diagonal))
    return _metric(weight, extent, None, 0.0)


# --------------------------------------------------------------------------
# Build


def _empty_tree(kind: str) -> LightTree:
    f3 = np.zeros((0, 3), np.float32)
    i0 = np.zeros(0, np.int32)
    return LightTree(kind, 0, f3, f3.copy(), f3.copy(), np.zeros(0, np.float32),
                     f3.copy(), i0, i0.copy(), i0.copy(), i0.copy())


def build_light_tree(kind, position, intensity, normal=None, seed=0,
                     scene_diagonal=1.0, radius=DEFAULT_RADIUS,
                     full_search=DEFAULT_FULL_SEARCH, merge_quantile=DEFAULT_MERGE_QUANTILE,
                     stats=None, cancel=None) -> LightTree:
    """Build the light tree of one light group.

    kind: "omni", "oriented" or "directional".
    position (N,3): light positions (unit directions towards the lights for
        directional lights).
    intensity (N,3): RGB intensity (W/sr; irradiance W/m^2 for directional).
    normal (N,3): unit normals, required for oriented lights, ignored else.
    seed: seed of numpy.random.default_rng for the representative choices.
    scene_diagonal: c in the metric for oriented lights.
    radius: PLOC search window half-width R.
    full_search: once at most this many clusters are left, every pair is a
        candidate (exact nearest neighbours for the top of the tree).
    merge_quantile: only mutual pairs with a metric at most this quantile of
        the nearest-neighbour metrics merge in an iteration (None: all).
    stats: optional dict, receives "iterations".
    cancel: a callback (cancel.check) checked before every iteration,
        every window offset's pass and between the steps of each merge (each
        one vectorised step over the clusters left), so Esc / SIGTERM does
        not wait for a tree over millions of VPLs; True raises
        cancel.Cancelled. It draws no random number: the tree is the same.

    Returns a LightTree with K = 2N - 1 nodes; N = 0 gives an empty tree
    (K = 0), N = 1 a single leaf root. Raises ValueError on bad input.
    """
    if kind not in LIGHT_KINDS:
        raise ValueError(f"kind must be one of {LIGHT_KINDS}, got {kind!r}")
    position = np.asarray(position, dtype=np.float64)
    intensity = np.asarray(intensity, dtype=np.float64)
    if position.ndim != 2 or position.shape[1] != 3:
        raise ValueError(f"position must have shape (N,3), got {position.shape}")
    n = position.shape[0]
    if intensity.shape != (n, 3):
        raise ValueError(f"intensity must have shape ({n},3), got {intensity.shape}")
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(intensity))):
        raise ValueError("light positions and intensities must be finite")
    oriented = kind == "oriented"
    if oriented:
        if normal is None:
            raise ValueError("oriented lights need normals")
        normal = np.asarray(normal, dtype=np.float64)
        if normal.shape != (n, 3):
            raise ValueError(f"normal must have shape ({n},3), got {normal.shape}")
        length = np.linalg.norm(normal, axis=1)
        if n and not (np.all(np.isfinite(length)) and np.all(length > 0)):
            raise ValueError("oriented light normals must be finite and non-zero")
        normal = normal / length[:, None] if n else normal
    radius = max(1, int(radius))
    full_search = int(full_search)
    c = float(scene_diagonal) if oriented else 0.0
    if n == 0:
        return _empty_tree(kind)

    k = 2 * n - 1
    rng = np.random.default_rng(seed)

    # Node storage indexed by creation id (leaf i = light i).
    bbox_min = np.empty((k, 3), np.float32)
    bbox_max = np.empty((k, 3), np.float32)
    node_int = np.empty((k, 3), np.float64)
    rep = np.empty(k, np.int32)
    left = np.full(k, -1, np.int32)
    right = np.full(k, -1, np.int32)
    pos32 = position.astype(np.float32)
    bbox_min[:n] = pos32
    bbox_max[:n] = pos32
    node_int[:n] = intensity
    rep[:n] = np.arange(n, dtype=np.int32)
    if oriented:
        cone_axis = np.empty((k, 3), np.float64)
        cone_angle = np.empty(k, np.float64)
        cone_axis[:n] = normal
        cone_angle[:n] = 0.0

    # Metric weight I_C: luminance; if a light's luminance is 0 (or less),
    # the sum of its channels, else a tiny epsilon, so merging still works.
    w_leaf = intensity @ LUMINANCE64
    w_leaf = np.where(w_leaf > 0, w_leaf, np.maximum(intensity.sum(axis=1), 0.0))
    w_leaf = np.where(w_leaf > 0, w_leaf, _ZERO_WEIGHT)

    # Active clusters, in Morton order of the light positions. Structure of
    # arrays (3, M) for the boxes and axes: one contiguous row per coordinate.
    check_cancel(cancel)
    order = np.argsort(_morton3_30(position), kind="stable")
    check_cancel(cancel)
    a_id = order.astype(np.int64)
    a_min = np.ascontiguousarray(pos32[order].T)  # (3, M) float32
    a_max = a_min.copy()
    a_w = w_leaf[order]
    if oriented:
        a_axis = np.ascontiguousarray(normal[order].T)  # (3, M) float64
        a_angle = np.zeros(n, np.float64)
    c2 = c * c

    next_id = n
    n_iter = 0
    while a_id.shape[0] > 1:
        check_cancel(cancel)
        n_iter += 1
        m = a_id.shape[0]
        best = np.full(m, np.inf)
        nn = np.full(m, -1, np.int64)
        idx = np.arange(m)
        if m <= full_search:
            # Few clusters left (the top of the tree, where the metric is
            # largest): every pair is a candidate, one (m, m) pass.
            d = _pair_metric(a_min[:, :, None], a_max[:, :, None], a_w[:, None],
                             a_min[:, None, :], a_max[:, None, :], a_w[None, :],
                             a_axis[:, :, None] if oriented else None,
                             a_angle[:, None] if oriented else None,
                             a_axis[:, None, :] if oriented else None,
                             a_angle[None, :] if oriented else None, c2)
            d[idx, idx] = np.inf
            best = d.min(axis=1)
            tie = d == best[:, None]
            h = np.where(tie, _pair_hash(a_id[:, None], a_id[None, :]),
                         np.iinfo(np.uint64).max)
            nn = np.argmin(h, axis=1)
        else:
            # Nearest neighbour within the window, one pass per offset r: the
            # metric of merging cluster i with i + r serves both i and i + r.
            for r in range(1, min(radius, m - 1) + 1):
                check_cancel(cancel)
                d = _pair_metric(a_min[:, :-r], a_max[:, :-r], a_w[:-r],
                                 a_min[:, r:], a_max[:, r:], a_w[r:],
                                 a_axis[:, :-r] if oriented else None,
                                 a_angle[:-r] if oriented else None,
                                 a_axis[:, r:] if oriented else None,
                                 a_angle[r:] if oriented else None, c2)
                _update_nearest(best[:-r], nn[:-r], d, idx[r:], a_id, np.s_[:-r])
                _update_nearest(best[r:], nn[r:], d, idx[:-r], a_id, np.s_[r:])

        # Mutual nearest neighbours merge; the merged node takes the left slot.
        check_cancel(cancel)
        mutual = nn[nn] == idx
        if merge_quantile is not None and m > full_search:
            mutual &= best <= np.quantile(best, merge_quantile)
        li = np.nonzero(mutual & (idx < nn))[0]
        if li.shape[0] == 0:
            # Cannot happen with the strict (metric, hash) order unless the
            # metric is NaN; force-merge the best pair so the loop ends.
            i = int(np.argmin(np.where(np.isnan(best), np.inf, best)))
            j = int(nn[i]) if nn[i] >= 0 else (i + 1 if i + 1 < m else i - 1)
            li = np.array([min(i, j)])
            ri = np.array([max(i, j)])
        else:
            ri = nn[li]
        nb = li.shape[0]
        check_cancel(cancel)
        new_id = np.arange(next_id, next_id + nb)
        next_id += nb

        id_l, id_r = a_id[li], a_id[ri]
        new_min = np.minimum(a_min[:, li], a_min[:, ri])  # float32, contains both
        new_max = np.maximum(a_max[:, li], a_max[:, ri])
        w_l, w_r = a_w[li], a_w[ri]
        new_w = w_l + w_r
        # Walter et al. 2005, sec. 4.1: representative of the left child
        # with probability I_left / (I_left + I_right).
        take_left = rng.random(nb) * new_w < w_l
        bbox_min[new_id] = new_min.T
        bbox_max[new_id] = new_max.T
        node_int[new_id] = node_int[id_l] + node_int[id_r]
        rep[new_id] = np.where(take_left, rep[id_l], rep[id_r])
        left[new_id] = id_l
        right[new_id] = id_r
        if oriented:
            check_cancel(cancel)
            new_axis, new_angle = _cone_union(a_axis[:, li].T, a_angle[li],
                                              a_axis[:, ri].T, a_angle[ri])
            cone_axis[new_id] = new_axis
            cone_angle[new_id] = new_angle

        a_id[li] = new_id
        a_min[:, li] = new_min
        a_max[:, li] = new_max
        a_w[li] = new_w
        check_cancel(cancel)
        keep = np.ones(m, bool)
        keep[ri] = False
        a_id, a_min, a_max, a_w = a_id[keep], a_min[:, keep], a_max[:, keep], a_w[keep]
        if oriented:
            a_axis[:, li] = new_axis.T
            a_angle[li] = new_angle
            a_axis, a_angle = a_axis[:, keep], a_angle[keep]
    assert next_id == k
    check_cancel(cancel)
    if stats is not None:
        stats["iterations"] = n_iter

    # Renumber in reverse creation order: root = node 0, parents before
    # children.
    rev = slice(None, None, -1)

    def remap(child):
        child = child[rev]
        return np.where(child >= 0, (k - 1) - child, -1).astype(np.int32)

    node_light = np.full(k, -1, np.int32)
    node_light[:n] = np.arange(n, dtype=np.int32)
    if oriented:
        axis32 = cone_axis[rev].astype(np.float32)
        cos32 = _cone_cos_float32(cone_angle[rev])
        # leaves: the light's normal, cos = 1
        cos32[k - n:] = np.float32(1.0)
    else:
        axis32 = np.zeros((k, 3), np.float32)
        axis32[:, 2] = 1.0
        cos32 = np.full(k, -1.0, np.float32)
    return LightTree(
        kind=kind,
        n_lights=n,
        node_bbox_min=np.ascontiguousarray(bbox_min[rev]),
        node_bbox_max=np.ascontiguousarray(bbox_max[rev]),
        node_cone_axis=np.ascontiguousarray(axis32),
        node_cone_cos=np.ascontiguousarray(cos32),
        node_intensity=np.ascontiguousarray(node_int[rev].astype(np.float32)),
        node_rep=np.ascontiguousarray(rep[rev]),
        node_left=remap(left),
        node_right=remap(right),
        node_light=np.ascontiguousarray(node_light[rev]),
    )


@dataclasses.dataclass
class SpotCones:
    """Per node (K nodes of a light forest's node space) the bounding cone of
    its spot lights' emission, for the omni nodes' bound (bounds.spot_table,
    bounds._spot_factor_ub). The orientation bounds of Conty Estevez & Kulla
    2018 (many-light trees), as Cycles' light tree bounds a spot
    (spot_light_tree_parameters) and merges bounding cones: theta_o covers
    every spot's axis, theta_e is the spot's half-angle (the blend narrows
    the lit cone, never widens it).

    axis (K,3) float32 unit, cos_o (K,) float32: every spot axis of the node
        lies within theta_o = acos(cos_o) of axis (cos_o rounded towards -1,
        _cone_cos_float32; -1 with a plain omni light below the node).
    cos_half_min, cos_half_max (K,) float32: min and max of the lights'
        cos_half (cos theta_e); -2 below a plain omni light (no cone).
    blend_min (K,) float32: the smallest blend (0 below a plain omni light).
    axis_norm (K,) float32: the largest |spot axis| (Scene allows 1e-3 off
        unit: cos_axis = dot(-wi, a) <= |a| cos(angle(-wi, a)))."""

    axis: np.ndarray
    cos_o: np.ndarray
    cos_half_min: np.ndarray
    cos_half_max: np.ndarray
    blend_min: np.ndarray
    axis_norm: np.ndarray


def node_spot_cones(shared, other, leaf_light, roots, spot_axis, spot_cos_half, spot_blend) -> SpotCones:
    """SpotCones of a node space: shared, other (K,) the children (-1 at
    leaves), leaf_light (K,) the omni light of a leaf (-1: any other node),
    roots the trees' roots; spot_axis (N,3), spot_cos_half (N,) (< -1: a
    plain omni light), spot_blend (N,) of the N omni lights.

    Vectorised: the leaves' cones (a spot: its axis, theta_o = 0), then the
    unions (_cone_union) from the deepest level up, one numpy pass per
    level. Nodes that are not omni leaves nor above one: no cone."""
    k = shared.shape[0]
    axis = np.zeros((k, 3))
    axis[:, 2] = 1
    angle = np.full(k, np.pi)
    ch_min = np.full(k, -2.0)
    ch_max = np.full(k, -2.0)
    blend = np.zeros(k)
    norm = np.ones(k)
    lf = np.flatnonzero(leaf_light >= 0)
    light = leaf_light[lf]
    ch = np.asarray(spot_cos_half, np.float64)[light]
    spot = ch >= -1
    sl, li = lf[spot], light[spot]
    a = np.asarray(spot_axis, np.float64)[li]
    n = np.linalg.norm(a, axis=1)
    axis[sl] = a / np.maximum(n, 1e-30)[:, None]
    angle[sl] = 0.0
    ch_min[sl] = ch_max[sl] = ch[spot]
    blend[sl] = np.asarray(spot_blend, np.float64)[li]
    norm[sl] = np.maximum(n, 1.0)
    # Levels from the roots down, then unions from the deepest level up.
    level = np.asarray(roots, np.int64)
    levels = []
    while level.size:
        internal = level[shared[level] >= 0]
        levels.append(internal)
        level = np.concatenate([shared[internal], other[internal]]).astype(np.int64)
    for internal in reversed(levels):
        s, o = shared[internal], other[internal]
        axis[internal], angle[internal] = _cone_union(axis[s], angle[s], axis[o], angle[o])
        ch_min[internal] = np.minimum(ch_min[s], ch_min[o])
        ch_max[internal] = np.maximum(ch_max[s], ch_max[o])
        blend[internal] = np.minimum(blend[s], blend[o])
        norm[internal] = np.maximum(norm[s], norm[o])
    # a plain omni light below the node: no cone (theta_o = pi, cos_half -2)
    plain = ch_min < -1
    angle[plain] = np.pi
    cos_o = np.where(angle <= 0, np.float32(1), _cone_cos_float32(angle)).astype(np.float32)
    return SpotCones(axis=axis.astype(np.float32), cos_o=cos_o,
                     cos_half_min=ch_min.astype(np.float32), cos_half_max=ch_max.astype(np.float32),
                     blend_min=blend.astype(np.float32), axis_norm=norm.astype(np.float32))
