"""Cut refinement (Walter et al. 2005, sec. 3-4) as a wavefront over a batch
of shading points.

Per shading point the cut starts with the root of every light tree and is
refined until every node's error bound is at most ``error`` times the total
estimate (Walter 2005, eq. 3 with Weber's law, sec. 4) or the cut holds
``max_cut`` nodes. Instead of one heap per point, all points of a batch
refine together in rounds: every node whose bound exceeds its point's current
threshold is replaced by its two children in the same round, and all the new
shadow rays of the round go to Embree in one batch. Nodes that meet the
threshold are parked in a dense per-point store; when a point's estimate
drops (an occluded child), its parked nodes are checked again, so the final
cut satisfies the same criterion as Walter's greedy refinement. Near
``max_cut`` only the largest errors are refined, as the greedy order would.

The child that shares its parent's representative reuses the parent's
visibility (Walter 2005, sec. 4.1): its estimate is the parent's M*G*V times
its own intensity, with no new shadow ray.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from . import bounds as _bounds
from .lighttree import build_light_tree
from .shading import LUMINANCE, luminance
from .shadow import shadow_offset, shadowed_mg
from .timing import PhaseTimer

KINDS = ("omni", "oriented", "directional")
GROUPS = ("direct", "indirect")


@dataclasses.dataclass
class LightForest:
    """The three light trees concatenated into one node space of K nodes.

    Node arrays (K, ...): bbox_min/max (K,3), cone_axis (K,3), cone_cos (K,),
    intensity (K,3) float32, rep (K,) int32 light index within the node's kind,
    kind (K,) int8 index into KINDS, shared (K,) / other (K,) int32 global ids
    of the child that keeps the node's representative and of the other child
    (-1 at leaves), leaf (K,) bool. roots: global ids of the trees' roots."""

    bbox_min: np.ndarray
    bbox_max: np.ndarray
    cone_axis: np.ndarray
    cone_cos: np.ndarray
    intensity: np.ndarray
    rep: np.ndarray
    kind: np.ndarray
    shared: np.ndarray
    other: np.ndarray
    leaf: np.ndarray
    roots: np.ndarray
    n_lights: int
    build_seconds: float = 0.0
    omni_tree: object = None  # the omni LightTree (its node ids are forest ids 0..K_omni-1)
    # (K,) float32 max over channels of I_node / I_parent (0 at roots): a
    # child's error bound is at most its parent's times this ratio.
    parent_ratio: np.ndarray | None = None
    # (K,) int8 GROUPS index: 0 direct light, 1 indirect (the VPL tree, an
    # oriented tree over the scene's last n_vpl oriented lights).
    group: np.ndarray | None = None
    # d_min^2 of the VPLs' clamped G (0: none): bounds the VPL nodes' G.
    vpl_min_d2: float = 0.0

    @classmethod
    def build(cls, scene, seed: int = 0) -> "LightForest":
        t0 = time.perf_counter()
        diag = max(scene.diagonal(), 1e-6)
        v0 = scene.vpl_start  # oriented lights [v0, N) are VPLs: their own tree
        sources = [  # (kind index, group, light index offset, position, intensity, normal)
            (0, 0, 0, scene.omni_position, scene.omni_intensity, None),
            (1, 0, 0, scene.oriented_position[:v0], scene.oriented_intensity[:v0],
             scene.oriented_normal[:v0]),
            (2, 0, 0, scene.directional_direction, scene.directional_irradiance, None),
            (1, 1, v0, scene.oriented_position[v0:], scene.oriented_intensity[v0:],
             scene.oriented_normal[v0:]),
        ]
        parts, offset, roots, omni_tree = [], 0, [], None
        for k, group, light_offset, position, intensity, normal in sources:
            kind = KINDS[k]
            if position.shape[0] == 0:
                continue
            tree = build_light_tree(kind, position, intensity, normal=normal, seed=seed + k + 3 * group,
                                    scene_diagonal=diag)
            if kind == "omni":
                omni_tree = tree
            n_nodes = tree.node_rep.shape[0]
            left, right = tree.node_left, tree.node_right
            internal = left >= 0
            left_shares = np.zeros(n_nodes, bool)
            left_shares[internal] = tree.node_rep[left[internal]] == tree.node_rep[internal]
            shared = np.where(internal, np.where(left_shares, left, right), -1)
            other = np.where(internal, np.where(left_shares, right, left), -1)
            parts.append(dict(
                bbox_min=tree.node_bbox_min, bbox_max=tree.node_bbox_max,
                cone_axis=tree.node_cone_axis, cone_cos=tree.node_cone_cos,
                intensity=tree.node_intensity, rep=tree.node_rep + light_offset,
                kind=np.full(n_nodes, k, np.int8), group=np.full(n_nodes, group, np.int8),
                shared=np.where(shared >= 0, shared + offset, -1),
                other=np.where(other >= 0, other + offset, -1),
                leaf=~internal))
            roots.append(offset)  # root = node 0 of each tree
            offset += n_nodes
        if not parts:
            raise ValueError("the scene has no lights")
        cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        for key in ("bbox_min", "bbox_max", "cone_axis", "cone_cos", "intensity"):
            cat[key] = np.ascontiguousarray(cat[key], np.float32)
        for key in ("rep", "shared", "other"):
            cat[key] = cat[key].astype(np.int32)
        cat["parent_ratio"] = _parent_ratio(cat["intensity"], cat["shared"], cat["other"])
        vpl_min_d2 = float(scene.vpl_clamp) ** 2 if scene.n_vpl else 0.0
        return cls(roots=np.asarray(roots, np.int32), n_lights=scene.n_lights,
                   build_seconds=time.perf_counter() - t0, omni_tree=omni_tree,
                   vpl_min_d2=vpl_min_d2, **cat)

    @property
    def has_indirect(self) -> bool:
        return self.group is not None and bool((self.group == 1).any())


def _parent_ratio(intensity, shared, other):
    """(K,) max_c I_child,c / I_parent,c for every node (0 at the roots).

    The upper bound of M*G over a parent's box holds for every light of its
    children (Walter et al. 2005, sec. 4.1: bounds only shrink down the tree),
    so err_child = lum(ub_child * I_child) <= lum(ub_parent * I_child)
    <= err_parent * max_c (I_child,c / I_parent,c)."""
    ratio = np.zeros(intensity.shape[0], np.float32)
    parents = np.flatnonzero(shared >= 0)
    for children in (shared[parents], other[parents]):
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(intensity[parents] > 0, intensity[children] / intensity[parents], 0)
        # float32 safety: a little above the exact ratio.
        ratio[children] = r.max(axis=1) * np.float32(1 + 1e-6)
    return ratio


@dataclasses.dataclass
class CutResult:
    """Per shading point of a batch (P,): radiance (P,3) float64, cut_size,
    shadow_rays (int32), error_bound (sum of the cut's error bounds, float64,
    luminance), and phase timings in seconds. indirect (P,3) float64: the
    part of radiance from the VPL tree (GROUPS "indirect"), None when the
    lights hold no VPLs."""

    radiance: np.ndarray
    cut_size: np.ndarray
    shadow_rays: np.ndarray
    error_bound: np.ndarray
    timings: dict
    indirect: np.ndarray | None = None


# Frontier and parked entries are records of 8 four-byte columns (32 bytes:
# numpy's np.take moves such rows with one fixed-size copy, ~2.5x faster per
# entry than 5 gathers of separate arrays): point and node (int32), M*G*V (3
# float32), error bound (float32), proven visible (int32 0/1), lazy depth
# (int32: levels since the error was last bounded for the node itself, 0 if
# it was; see LAZY_FACTOR).
_PT, _NODE, _MGV, _ERR, _VIS, _LAZY = 0, 1, slice(2, 5), 5, 6, 7
_REC = 8
# Lazy bounds: a child whose inherited bound (its parent's bound times the
# intensity ratio, an upper bound of its own) exceeds LAZY_FACTOR times its
# point's threshold is refined in the next round without a bound of its own,
# for up to LAZY_DEPTH levels below the last node bounded exactly (deeper,
# the inherited bound has lost the geometric terms' tightening and would
# refine nodes that meet the threshold). Exact bounds decide only for the
# few children near the threshold: on the benchmark room (N = 4,000) 96% of
# the children bounded exactly were refined anyway. Measured at 320x240,
# error 0.02, N = 4,000, against LAZY_DEPTH = 0 (off): point-light room
# exact bounds -41%, cut +0.25%, shadow rays +0.15%; partitions -37%,
# +0.82%, +0.04%. Not below oriented nodes: a child's cone often culls
# what its parent's does not, and lazy children were refined instead
# (conference direct light: cut +3%; with VPLs +25%).
LAZY_FACTOR = np.float32(2.0)
LAZY_DEPTH = 2
_BLOCK = 4096  # records written per block (2 x 4096 x 32 bytes: in L2)


def _records(pt, node, mgv, err):
    """(E, _REC) float32 records (the int32 columns through a view)."""
    rec = np.zeros((pt.shape[0], _REC), np.float32)
    rec_i = rec.view(np.int32)
    rec_i[:, _PT] = pt
    rec_i[:, _NODE] = node
    rec[:, _MGV] = mgv
    rec[:, _ERR] = err
    return rec


class _ParkedCuts:
    """The cut nodes that met the error criterion when last checked, as
    chunks appended once per round. park() takes frontier records (see
    _records) and keeps their columns as contiguous arrays (pt int32, node
    int32, mgv (E,3), err), split while the records are still in cache, and
    the chunk's runs of one point, over which totals() sums at the end.

    live (P,) counts each point's parked nodes; max_err (P,) their largest
    error bound, so a point whose threshold dropped below it is known
    without a scan. pull() does not rewrite the store: it reads only the
    runs of the points concerned and marks the pulled entries dead (error
    -inf, mgv 0); totals() counts them as zero."""

    def __init__(self, n_points: int):
        self._chunks: list[tuple] = []  # (pt, node, mgv, err)
        self._runs: list[tuple] = []    # per chunk: its points' runs (point, start, length)
        self.live = np.zeros(n_points, np.int32)
        self.max_err = np.full(n_points, -1.0, np.float32)
        self.n_points = n_points

    def park(self, rec: np.ndarray):
        """Append records (E, _REC); their points must be sorted."""
        if rec.shape[0] == 0:
            return
        rec_i = rec.view(np.int32)
        pt = np.ascontiguousarray(rec_i[:, _PT])
        mgv = np.empty((rec.shape[0], 3), np.float32)
        for c in range(3):
            mgv[:, c] = rec[:, 2 + c]
        err = np.ascontiguousarray(rec[:, _ERR])
        self._chunks.append((pt, np.ascontiguousarray(rec_i[:, _NODE]), mgv, err))
        run_start = np.flatnonzero(np.r_[True, pt[1:] != pt[:-1]])
        run_pt = pt[run_start]
        run_len = np.diff(np.r_[run_start, pt.size])
        self._runs.append((run_pt, run_start, run_len))
        self.live[run_pt] += run_len.astype(np.int32)
        self.max_err[run_pt] = np.maximum(self.max_err[run_pt], np.maximum.reduceat(err, run_start))

    def totals(self, intensity, group=None):
        """Sums over each point's parked entries: radiance (P,3) float64 =
        sum of M*G*V * I_node, error bound (P,) float64 and, with group (K,)
        int8 (GROUPS index per node), the part of radiance from group-1
        (indirect) nodes, else None. Each chunk is summed over its runs of
        one point (np.add.reduceat, float32 within a run of one round) and
        the runs added per point (a point has one run per chunk). Pulled
        entries add nothing (mgv 0, err -inf taken as 0)."""
        n = self.n_points
        radiance = np.zeros((n, 3))
        err_sum = np.zeros(n)
        indirect = np.zeros((n, 3)) if group is not None else None
        for (pt, node, mgv, err), (run_pt, run_start, _) in zip(self._chunks, self._runs):
            contrib = mgv * np.take(intensity, node, axis=0)
            radiance[run_pt] += np.add.reduceat(contrib, run_start, axis=0)
            err_sum[run_pt] += np.add.reduceat(np.maximum(err, 0), run_start)
            if indirect is not None:
                contrib *= (np.take(group, node) == 1)[:, None]
                indirect[run_pt] += np.add.reduceat(contrib, run_start, axis=0)
        return radiance, err_sum, indirect

    def pull(self, threshold: np.ndarray) -> np.ndarray:
        """Remove and return, sorted by point, as frontier records, the
        entries whose error bound exceeds threshold[pt] (points whose
        estimate dropped since)."""
        # Only the runs of points whose max_err exceeds the threshold can
        # hold such entries.
        need = self.max_err > threshold
        outs = []
        for (pt, node, mgv, err), (run_pt, run_start, run_len) in zip(self._chunks, self._runs):
            r = np.flatnonzero(np.take(need, run_pt))
            if r.size == 0:
                continue
            starts, lens = run_start[r], run_len[r]
            idx = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(int(lens.sum()))
            out = idx[np.take(err, idx) > np.take(threshold, np.take(pt, idx))]
            if out.size:
                outs.append((np.take(pt, out), np.take(node, out), np.take(mgv, out, axis=0),
                             np.take(err, out)))
                err[out] = -np.inf
                mgv[out] = 0
        if outs:
            o_pt, o_node, o_mgv, o_err = (np.concatenate(parts) for parts in zip(*outs))
        else:
            o_pt = o_node = np.zeros(0, np.int32)
            o_mgv, o_err = np.zeros((0, 3), np.float32), np.zeros(0, np.float32)
        self.live -= np.bincount(o_pt, minlength=self.n_points).astype(np.int32)
        # What stays parked is <= threshold: an upper bound of max_err (exact
        # enough: a later recheck at a lower threshold scans again).
        np.minimum(self.max_err, threshold, out=self.max_err)
        order = np.argsort(o_pt, kind="stable")
        return _records(np.take(o_pt, order), np.take(o_node, order), np.take(o_mgv, order, axis=0),
                        np.take(o_err, order))


class _RefineTables:
    """Per-node tables of a forest for the refinement (built once per forest).

    children (K, 8) int32 rows (32 bytes: one gather per refined node):
    shared child, other child, their bound ratios (float32 bits; 0 at a
    leaf child, whose error is 0), the other child's representative and
    kind, and 1 where the children may take lazy bounds.
    ilum (K, 4) float32: intensity * LUMINANCE (and 0), so that a node's luminance
    contribution is a 4-wide gather and a dot product.
    single_kind: the kind index when the forest has one light kind, else None."""

    def __init__(self, forest):
        k = forest.rep.shape[0]
        children = np.zeros((k, 8), np.int32)
        internal = np.flatnonzero(forest.shared >= 0)
        sh, ot = forest.shared[internal], forest.other[internal]
        children[internal, 0] = sh
        children[internal, 1] = ot
        ratio = np.where(forest.leaf, np.float32(0), forest.parent_ratio).astype(np.float32)
        cf = children.view(np.float32)
        cf[internal, 2] = ratio[sh]
        cf[internal, 3] = ratio[ot]
        children[internal, 4] = forest.rep[ot]
        children[internal, 5] = forest.kind[ot]
        # lazy bounds below the node (LAZY_FACTOR): not under oriented
        # nodes, whose children's cones often cull what the parent's does not
        children[internal, 6] = forest.kind[internal] != KINDS.index("oriented")
        self.children = children
        ilum = np.zeros((k, 4), np.float32)
        ilum[:, :3] = forest.intensity * LUMINANCE
        self.ilum = ilum
        present = np.unique(forest.kind)
        self.single_kind = int(present[0]) if present.size == 1 else None


def _refine_tables(forest) -> _RefineTables:
    cache = getattr(forest, "_refine_cache", None)
    if cache is None or cache[0] is not forest.shared:
        cache = forest._refine_cache = (forest.shared, _RefineTables(forest))
    return cache[1]


def _shadowed_pairs(scene, points, pt, kinds, rep, tracer, offset_scale, timer, stats_rays, n_points,
                    known_visible=None):
    """M*G*V (E,3) float32 of lights rep (E,) of kinds (E,) int (or one kind
    index for all) at points pt; one shadow ray per pair with non-zero M*G
    (none where known_visible), counted per point into stats_rays."""
    if np.ndim(kinds) == 0:
        groups = [(int(kinds), None)]
    else:
        counts = np.bincount(kinds, minlength=len(KINDS))
        groups = [(k, None if counts[k] == pt.size else np.flatnonzero(kinds == k))
                  for k in range(len(KINDS)) if counts[k]]
    if len(groups) == 1 and groups[0][1] is None:
        mgv, traced_pt = shadowed_mg(KINDS[groups[0][0]], points, pt, rep, scene, tracer, offset_scale,
                                     timer, known_visible)
        with timer("cut_selection"):
            stats_rays += np.bincount(traced_pt, minlength=n_points).astype(np.int32)
        return mgv
    mgv = np.zeros((pt.size, 3), np.float32)
    for k, sel in groups:
        kv = None if known_visible is None else np.take(known_visible, sel)
        mgv[sel], traced_pt = shadowed_mg(KINDS[k], points, np.take(pt, sel), np.take(rep, sel), scene,
                                          tracer, offset_scale, timer, kv)
        with timer("cut_selection"):
            stats_rays += np.bincount(traced_pt, minlength=n_points).astype(np.int32)
    return mgv


def _gather_kind(forest, scene, points, pt, nodes, tracer, offset_scale, timer, stats_rays, n_points,
                 known_visible=None, counts=None):
    """M*G*V (E,3) float32 of the representatives of `nodes` at points `pt`;
    one shadow ray per pair with non-zero M*G (none where known_visible),
    counted per point into stats_rays. counts (R,) or None: nodes (R,) are
    per entry, entry r's node for its counts[r] consecutive pairs (looked
    up once per entry, then repeated)."""
    if pt.size == 0:
        return np.zeros((0, 3), np.float32)
    with timer("cut_selection"):
        single = _refine_tables(forest).single_kind
        kinds = single if single is not None else np.take(forest.kind, nodes)
        rep = np.take(forest.rep, nodes)
        if counts is not None and counts.size != pt.size:  # (all 1: already per pair)
            rep = np.repeat(rep, counts)
            if single is None:
                kinds = np.repeat(kinds, counts)
    return _shadowed_pairs(scene, points, pt, kinds, rep, tracer, offset_scale,
                           timer, stats_rays, n_points, known_visible)


def _rowdot(a, b):
    """Row-wise dot product of the first 3 columns: (E,>=3), (E,>=3) -> (E,)."""
    out = a[:, 0] * b[:, 0]
    out += a[:, 1] * b[:, 1]
    out += a[:, 2] * b[:, 2]
    return out


def _bound_codes(forest):
    """(code, kind, min_d2, diffuse_only) of the node codes that need bounds
    (_error_bounds); VPLs: clamped G, the diffuse lobe only (shading.eval_mg)."""
    return [(k, kind, 0.0, False) for k, kind in enumerate(KINDS)] + [
        (len(KINDS) + 1, "oriented", forest.vpl_min_d2, True)]


def _bound_tables(forest):
    """(bounds.NodeTable, code (K,) intp) of a forest, built once: the node
    arrays packed for bounds.error_bound, and per node the kind index,
    len(KINDS) at leaves, len(KINDS) + 1 for the VPL tree's internal nodes
    (oriented, G clamped)."""
    cache = getattr(forest, "_bounds_cache", None)
    if cache is None or cache[0] is not forest.bbox_min:
        table = _bounds.NodeTable(forest.bbox_min, forest.bbox_max, forest.intensity,
                                  forest.cone_axis, forest.cone_cos)
        code = np.where(forest.leaf, len(KINDS), forest.kind).astype(np.intp)
        if forest.group is not None:
            code[(forest.group == 1) & ~forest.leaf] = len(KINDS) + 1
        cache = forest._bounds_cache = (forest.bbox_min, table, code)
    return cache[1], cache[2]


def _error_bounds(forest, points, pt, nodes, timer):
    """Luminance error bound (E,) float32 of each (point, node); 0 at leaves."""
    with timer("cut_selection"):
        table, code = _bound_tables(forest)
        codes = np.take(code, nodes)
        counts = np.bincount(codes, minlength=len(KINDS) + 2)
        err = None
        for k, kind, min_d2, diffuse in _bound_codes(forest):
            if counts[k] == 0:
                continue
            if counts[k] == nodes.size:
                return _bounds.error_bound(kind, points, pt, table, nodes, min_d2, diffuse)
            if err is None:
                err = np.zeros(pt.size, np.float32)
            sel = np.flatnonzero(codes == k)
            err[sel] = _bounds.error_bound(kind, points, np.take(pt, sel), table, np.take(nodes, sel),
                                           min_d2, diffuse)
        return err if err is not None else np.zeros(pt.size, np.float32)


class FullVisibility:
    """Lower bounds for nodes proven fully visible (seed sec. 3.1, second
    problem): when the shaft between a shading point and a node's box holds
    no geometry (Haines & Wallace 1991, shaft.shafts_empty), every light of
    the node is visible, the node's contribution is at least its lower bound
    (lowerbounds.lower_bound_mg) and its error at most (upper - lower) bound;
    its descendants are then visible too and need no shadow ray.

    Shafts start where shadow rays start (x + geo_normal * offset). A shadow
    ray leaves that apex along the direction from x to the light and stops
    2 offsets short, so it ends within one offset of the segment from the
    apex to the light: the node boxes are widened by 1.5 offsets, and an
    empty shaft then contains every shadow ray to the node's lights. Directional nodes are never proven (their
    shaft is unbounded).

    One shaft per group of points (amortised): the shading points of a batch
    are grouped by a world-space grid of about group_pixels x group_pixels
    pixel footprints (the footprint: the median distance between
    consecutive points of the batch, neighbouring pixels of a tile row) and
    by the dominant axis and side of their geometric normal. A shaft from
    the box of a group's apexes to the node's box (shaft.shafts_empty with
    a box apex: the hull of both boxes) that is empty proves the node
    visible from every point of the group; its answer is kept for the batch
    per (group, node), so later points and rounds of the group reuse it.
    Pairs whose group shaft is not empty get their own point shaft when
    point_fallback is set. group_pixels = 0: one shaft per point."""

    def __init__(self, scene, forest: "LightForest", offset_scale: float, bvh=None,
                 group_pixels: int = 0, point_fallback: bool = True):
        from .lowerbounds import node_spot_free
        from .shaft import TriangleBVH
        self.bvh = bvh if bvh is not None else TriangleBVH(scene.tri_vertices)
        self.offset = np.float32(offset_scale)
        spot_free = np.zeros(forest.rep.shape[0], bool)
        if forest.omni_tree is not None:
            k = forest.omni_tree.node_rep.shape[0]
            spot_free[:k] = node_spot_free(forest.omni_tree, scene.omni_spot_cos_half)
        self.spot_free = spot_free
        self.group_pixels = int(group_pixels)
        self.point_fallback = bool(point_fallback)
        self.shafts_tested = 0
        self.shafts_empty = 0

    def lower_errors(self, forest, points, pt, nodes):
        """Luminance lower bound (E,) of each (point, node)'s contribution,
        all lights assumed visible; 0 for directional nodes."""
        from .lowerbounds import lower_bound_mg
        out = np.zeros(pt.size, np.float32)
        kinds = np.take(forest.kind, nodes)
        if forest.has_indirect:
            # VPL nodes keep 0: the clamped G has no lower bound here
            kinds = np.where(np.take(forest.group, nodes) == 1, -1, kinds)
        for k, kind in enumerate(KINDS[:2]):  # omni, oriented
            sel = np.flatnonzero(kinds == k)
            if sel.size == 0:
                continue
            nd = np.take(nodes, sel)
            lb = lower_bound_mg(kind, points, np.take(pt, sel), np.take(forest.bbox_min, nd, axis=0),
                                np.take(forest.bbox_max, nd, axis=0), np.take(forest.cone_axis, nd, axis=0),
                                np.take(forest.cone_cos, nd), spot_free=np.take(self.spot_free, nd))
            out[sel] = luminance(lb * np.take(forest.intensity, nd, axis=0))
        return out

    def _batch(self, points):
        """Per batch (kept on the ShadingPoints, so each thread's batch has
        its own): apexes (P,3), group (P,) of each point, the groups' apex
        boxes lo, hi (G,3), and the proofs so far: sorted keys
        group * K + node and their answers."""
        state = getattr(points, "_shaft_groups", None)
        if state is not None:
            return state
        apex = points.geo_normal * self.offset + points.position
        n = apex.shape[0]
        size = 0.0
        if self.group_pixels > 0 and n > 1:
            step = np.linalg.norm(np.diff(apex.astype(np.float64), axis=0), axis=1)
            size = float(np.median(step)) * self.group_pixels
        if size > 0:
            cell = np.floor(apex / size).astype(np.int64)
            gn = points.geo_normal
            axis = np.abs(gn).argmax(axis=1)
            side = np.take_along_axis(gn, axis[:, None], axis=1)[:, 0] > 0
            key = np.concatenate([cell, (2 * axis + side)[:, None]], axis=1)
            _, group = np.unique(key, axis=0, return_inverse=True)
            group = group.reshape(-1).astype(np.int64)
        else:
            group = np.arange(n, dtype=np.int64)
        n_groups = int(group.max()) + 1 if n else 0
        order = np.argsort(group, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(group[order]) != 0])
        lo = np.minimum.reduceat(apex[order], starts, axis=0) if n else np.zeros((0, 3), np.float32)
        hi = np.maximum.reduceat(apex[order], starts, axis=0) if n else np.zeros((0, 3), np.float32)
        state = dict(apex=apex, group=group, n_groups=n_groups, lo=lo, hi=hi,
                     size=np.bincount(group, minlength=n_groups),
                     keys=np.zeros(0, np.int64), vals=np.zeros(0, bool))
        points._shaft_groups = state
        return state

    def _shafts(self, forest, apex_lo, apex_hi, nodes):
        from .shaft import shafts_empty
        pad = np.float32(1.5) * self.offset
        empty = shafts_empty(self.bvh, apex_lo, np.take(forest.bbox_min, nodes, axis=0) - pad,
                             np.take(forest.bbox_max, nodes, axis=0) + pad, apex_max=apex_hi)
        self.shafts_tested += int(nodes.size)
        self.shafts_empty += int(empty.sum())
        return empty

    def prove(self, forest, points, pt, nodes):
        """(E,) bool: every shadow ray from point pt to a light of its node
        lies in an empty shaft (of the point's group, or of the point)."""
        st = self._batch(points)
        n_nodes = np.int64(forest.rep.shape[0])
        key = np.take(st["group"], pt) * n_nodes + nodes
        ukey, inv = np.unique(key, return_inverse=True)
        pos = np.searchsorted(st["keys"], ukey)
        found = pos < st["keys"].size
        found[found] = st["keys"][pos[found]] == ukey[found]
        answer = np.zeros(ukey.size, bool)
        answer[found] = st["vals"][pos[found]]
        new = np.flatnonzero(~found)
        if new.size:
            g, nd = np.divmod(ukey[new], n_nodes)
            answer[new] = self._shafts(forest, np.take(st["lo"], g, axis=0), np.take(st["hi"], g, axis=0), nd)
            keys = np.concatenate([st["keys"], ukey[new]])
            vals = np.concatenate([st["vals"], answer[new]])
            order = np.argsort(keys, kind="stable")
            st["keys"], st["vals"] = keys[order], vals[order]
        empty = answer[inv.reshape(-1)]
        if self.point_fallback:
            # the group's shaft is not empty: the point's own (a point
            # alone in its group has had it already)
            redo = np.flatnonzero(~empty & (np.take(st["size"], np.take(st["group"], pt)) > 1))
            if redo.size:
                a = np.take(st["apex"], np.take(pt, redo), axis=0)
                empty[redo] = self._shafts(forest, a, a, np.take(nodes, redo))
        return empty


def apply_invisibility(err, grid, cell, nodes):
    """Seed sec. 3.1: a node known to be invisible from the cell of its
    shading point (or block) gets an upper bound of 0. err (E,) is changed in
    place; cell (E,) from VisibilityGrid.cell_of (-1: unknown)."""
    if grid is not None and err.size:
        err[grid.invisible(cell, nodes)] = 0
    return err


def refine_cuts(points, forest: LightForest, scene, tracer, error: float = 0.02,
                max_cut: int = 1000, offset_scale: float | None = None,
                visibility=None, full_visibility: "FullVisibility | None" = None) -> CutResult:
    """Lightcuts for P shading points (a ShadingPoints batch).

    error: relative error threshold on luminance (Walter 2005: 2%).
    max_cut: the largest cut per point.
    visibility: optional VisibilityGrid (seed sec. 3.1, invisible clusters).
    full_visibility: optional FullVisibility (seed sec. 3.1, lower bounds)."""
    timings: dict = {}
    timer = PhaseTimer(timings)
    n_points = points.position.shape[0]
    if offset_scale is None:
        offset_scale = shadow_offset(scene)
    offset_scale = np.float32(offset_scale)
    stats_rays = np.zeros(n_points, np.int32)
    if n_points == 0:
        z = np.zeros(0)
        return CutResult(np.zeros((0, 3)), z.astype(np.int32), z.astype(np.int32), z, timings)
    max_cut = max(int(max_cut), len(forest.roots))
    tables = _refine_tables(forest)

    # Step 1: the cut of every point starts with the root of every tree.
    with timer("cut_selection"):
        n_roots = len(forest.roots)
        f_pt = np.repeat(np.arange(n_points, dtype=np.int32), n_roots)
        f_node = np.tile(forest.roots, n_points).astype(np.int32)
    f_mgv = _gather_kind(forest, scene, points, f_pt, f_node, tracer, offset_scale, timer, stats_rays, n_points)
    point_cell = visibility.cell_of(points.position) if visibility is not None else None
    f_err = _error_bounds(forest, points, f_pt, f_node, timer)
    if point_cell is not None:
        apply_invisibility(f_err, visibility, point_cell[f_pt], f_node)

    with timer("cut_selection"):
        # Running estimate per point, in luminance, for the threshold only (float64).
        estimate = np.bincount(f_pt, weights=_rowdot(f_mgv, np.take(tables.ilum, f_node, axis=0)),
                               minlength=n_points)
        front = _records(f_pt, f_node, f_mgv, f_err)  # the frontier, sorted by point
        parked = _ParkedCuts(n_points)
        # cut size = roots + refinements; nodes in the frontier per point
        cut_size = np.full(n_points, n_roots, np.int32)
        in_frontier = np.bincount(f_pt, minlength=n_points).astype(np.int32)

    while True:
        pulled = False
        with timer("cut_selection"):
            threshold = (error * estimate).astype(np.float32)
            if front.shape[0] == 0:
                # Converged for the frontier: parked nodes of points whose
                # estimate dropped since they were parked are checked again.
                # (Points whose cut is full are done.)
                recheck = np.where(parked.live < max_cut, threshold, np.float32(np.inf))
                if not (parked.max_err > recheck).any():
                    break
                front = parked.pull(recheck)
                front.view(np.int32)[:, _VIS] = 0  # (parking forgets the proof; safe)
                in_frontier = np.bincount(front.view(np.int32)[:, _PT], minlength=n_points).astype(np.int32)
                pulled = True
            front_i = front.view(np.int32)
            f_pt, f_node, f_err = front_i[:, _PT], front_i[:, _NODE], front[:, _ERR]
        if pulled:
            # Parked bounds may be inherited from the parent (looser): bound
            # the pulled nodes exactly before deciding.
            f_err[:] = _error_bounds(forest, points, f_pt, f_node, timer)
            if point_cell is not None:
                apply_invisibility(f_err, visibility, point_cell[f_pt], f_node)
        with timer("cut_selection"):
            thr = np.take(threshold, f_pt)
            want = f_err > thr
            if not (cut_size < max_cut).all():
                want &= np.take(cut_size, f_pt) < max_cut
        if full_visibility is not None and want.any():
            # Try to prove full visibility where the lower bound would make
            # refining unnecessary: (upper - lower) <= threshold.
            with timer("shaft_culling"):
                f_vis = front_i[:, _VIS] != 0
                cand = np.flatnonzero(want & ~f_vis & (np.take(forest.kind, f_node) < 2))
                lb = full_visibility.lower_errors(forest, points, f_pt[cand], f_node[cand])
                # An occluded representative (M*G*V = 0 while lb > 0) has a
                # blocked shadow ray inside the shaft: not empty, no test.
                useful = ((lb > 0) & (f_err[cand] - lb <= threshold[f_pt[cand]])
                          & (np.take(front[:, _MGV], cand, axis=0) > 0).any(axis=1))
                test, lb = cand[useful], lb[useful]
                if test.size:
                    empty = full_visibility.prove(forest, points, f_pt[test], f_node[test])
                    proven = test[empty]
                    front_i[proven, _VIS] = 1
                    f_err[proven] = np.maximum(f_err[proven] - lb[empty], 0)
                    want[proven] = False
        with timer("cut_selection"):
            # (only points that could exceed max_cut need the budget)
            if want.any() and (cut_size + in_frontier > max_cut).any():
                want = _limit_to_budget(want, f_pt, f_err, max_cut - cut_size, n_points)
            keep = np.flatnonzero(~want)
            want = np.flatnonzero(want)
            if keep.size:
                parked.park(front if want.size == 0 else np.take(front, keep, axis=0))
            if want.size == 0:
                front = front[:0]
                in_frontier[:] = 0
                continue
            parent = np.take(front, want, axis=0)
            parent_i = parent.view(np.int32)
            c_pt = np.ascontiguousarray(parent_i[:, _PT])
            c_thr = np.take(thr, want)
            # shared child, other child, bound ratios, other's rep and kind
            ch = np.take(tables.children, parent_i[:, _NODE], axis=0)
            kinds = tables.single_kind if tables.single_kind is not None else ch[:, 5]
            c_vis = parent_i[:, _VIS] != 0 if full_visibility is not None else None

        # Refine: the shared child keeps M*G*V; the other child needs a ray.
        o_mgv = _shadowed_pairs(scene, points, c_pt, kinds, ch[:, 4], tracer, offset_scale, timer,
                                stats_rays, n_points, c_vis)
        with timer("cut_selection"):
            # Estimate update: parent's estimate -> sum of the children's
            # (the shared child has the parent's M*G*V).
            delta = o_mgv - parent[:, _MGV]
            estimate += np.bincount(c_pt, weights=_rowdot(delta, np.take(tables.ilum, ch[:, 1], axis=0)),
                                    minlength=n_points)
            refined = np.bincount(c_pt, minlength=n_points).astype(np.int32)
            cut_size += refined
            np.multiply(refined, 2, out=in_frontier)
            # New frontier: the two children of every refined node, in point
            # order. Written column by column (1-D strided loops) in blocks
            # of _BLOCK parents, so that a block of records stays in cache
            # while its columns are filled.
            w = want.size
            front = np.zeros((w, 2, _REC), np.float32)  # (zero pages: vis needs no write without lower bounds)
            settled = np.empty((w, 2), bool)
            ch_f = ch.view(np.float32)
            lazy_thr = c_thr * LAZY_FACTOR
            for a in range(0, w, _BLOCK):
                b = min(a + _BLOCK, w)
                blk, blk_i = front[a:b], front[a:b].view(np.int32)
                par, par_i = parent[a:b], parent_i[a:b]
                # children's lazy depth if lazy: the parent's + 1, 0 when
                # the parent is as deep as allowed or its bound is infinite
                # (x inside its box: the inherited bound says nothing)
                d_next = par_i[:, _LAZY] + 1
                d_next *= (d_next <= LAZY_DEPTH) & (par[:, _ERR] < np.inf)
                d_next *= ch[a:b, 6]
                for j in range(2):
                    rec, rec_i = blk[:, j], blk_i[:, j]
                    rec_i[:, _PT] = c_pt[a:b]
                    rec_i[:, _NODE] = ch[a:b, j]
                    rec[:, _MGV] = par[:, _MGV] if j == 0 else o_mgv[a:b]
                    if c_vis is not None:
                        rec_i[:, _VIS] = par_i[:, _VIS]
                    # A child's bound is at most its parent's times the
                    # intensity ratio (0 at leaves); only children that this
                    # cannot settle are bounded exactly. (Not below a proven
                    # node: its error is upper - lower bound.) (inf * 0 = nan
                    # at a leaf: bounded exactly, to 0.)
                    err = np.multiply(ch_f[a:b, 2 + j], par[:, _ERR], out=rec[:, _ERR])
                    np.less_equal(err, c_thr[a:b], out=settled[a:b, j])
                    # far above the threshold: refined next round on the
                    # inherited bound (lazy depth > 0)
                    np.multiply(err > lazy_thr[a:b], d_next, out=rec_i[:, _LAZY])
            lazy = front.view(np.int32)[:, :, _LAZY]
            if c_vis is not None:
                settled &= ~c_vis[:, None]
                lazy *= ~c_vis[:, None]  # (proven nodes: upper - lower bound, exactly)
            # A point whose cut is now full (max_cut) is done: its children
            # keep the inherited bound (an upper bound all the same, summed
            # into the error-bound pass), as they are never refined again.
            unsettled = ~settled
            full = np.take(cut_size, c_pt) >= max_cut
            if full.any():
                unsettled &= ~full[:, None]
            exact = np.flatnonzero(unsettled.reshape(-1) & (lazy.reshape(-1) == 0))
            front = front.reshape(2 * w, _REC)
            front_i = front.view(np.int32)
            f_pt, f_node, f_err = front_i[:, _PT], front_i[:, _NODE], front[:, _ERR]
        if exact.size:
            # (fancy indexing: np.take would first copy the strided columns whole)
            f_err[exact] = _error_bounds(forest, points, f_pt[exact], f_node[exact], timer)
        if point_cell is not None:
            apply_invisibility(f_err, visibility, point_cell[f_pt], f_node)
        if full_visibility is not None:
            f_vis = front_i[:, _VIS] != 0
            if f_vis.any():
                with timer("shaft_culling"):
                    v = np.flatnonzero(f_vis)
                    f_err[v] = np.maximum(f_err[v] - full_visibility.lower_errors(forest, points, f_pt[v],
                                                                                  f_node[v]), 0)

    with timer("shading"):
        # Final radiance from the final cut: sum of M*G*V * I over its nodes.
        radiance, err_sum, indirect = parked.totals(forest.intensity,
                                                    forest.group if forest.has_indirect else None)
    if full_visibility is not None:
        timings["shafts_tested"] = float(full_visibility.shafts_tested)
        timings["shafts_empty"] = float(full_visibility.shafts_empty)
    return CutResult(radiance, parked.live.copy(), stats_rays, err_sum, timings, indirect)


def _limit_to_budget(want, f_pt, f_err, budget, n_points):
    """Where a point wants more refinements than its budget allows, keep only
    its `budget` largest errors (the greedy order of Walter 2005).
    f_pt (E,) sorted; f_err (E,) float32 >= 0 (or inf)."""
    # Only points whose frontier could exceed the budget are counted.
    maybe = np.bincount(f_pt, minlength=n_points) > budget
    cand = np.flatnonzero(want & np.take(maybe, f_pt))
    if cand.size == 0:
        return want
    over = np.bincount(np.take(f_pt, cand), minlength=n_points) > budget
    sel = cand[np.take(over, np.take(f_pt, cand))]
    if sel.size == 0:
        return want
    # Sort the over-budget candidates by (point, -error) with one stable sort
    # of an int64 key: point in the high word, and in the low word the
    # error's float32 bits reversed (non-negative floats order as their
    # bits), so equal keys are equal (point, error) pairs; keep rank < budget.
    p = np.take(f_pt, sel)
    bits = np.take(f_err, sel).view(np.int32).astype(np.int64)
    key = (p.astype(np.int64) << 32) | (np.int64(0x7FFFFFFF) - bits)
    order = np.argsort(key, kind="stable")
    sel, p = sel[order], p[order]
    run_start = np.flatnonzero(np.r_[True, p[1:] != p[:-1]])
    run_len = np.diff(np.r_[run_start, p.size])
    rank = np.arange(p.size) - np.repeat(run_start, run_len)
    drop = sel[rank >= budget[p]]
    want = want.copy()
    want[drop] = False
    return want
