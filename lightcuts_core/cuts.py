"""What the two cut refinements share (per-point cuts, lightcuts.py; coherent
block cuts, blockcuts.py): the refinement skeleton (`CutRefinement.run`),
its rules (the threshold with its floor, the parked nodes' recheck, the
cut-size budget, the lazy-bound depth, the roots), the result record, the
representatives' M*G*V with their shadow rays and the nodes' error bounds.
(reference.py returns the same record; refiners.py puts the three behind
one interface.)

The skeleton, one round per pass over the frontier of every cut of a batch
(Walter et al. 2005, sec. 4, as a wavefront; a cut's *owner* is a shading
point, or a block of them):

    start at the roots (gather M*G*V, bound)
    loop:
        threshold = error x max(estimate, floor) per owner
        frontier empty: recheck the parked nodes of owners whose threshold
            dropped below their bound (bounded exactly again); none: done
        want = bound > threshold and cut < max_cut
        (lower bounds: prove nodes fully visible instead of refining them)
        (block cuts: split incoherent blocks, then start the round again)
        budget: near max_cut only the largest bounds are refined
        park the others; replace the wanted nodes by their two children
            (the shared child keeps its parent's M*G*V, the other gets a
            shadow ray; children inherit their parent's bound times the
            intensity ratio; lazy ones are refined again on it, the others
            bounded exactly)
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import bounds as _bounds
from .lightforest import CODE_VPL
from .scene import LIGHT_KINDS
from .shadow import shadowed_mg
from .timing import PhaseTimes


@dataclasses.dataclass
class CutStats:
    """What one refinement measured over its batch (a tile): `times` the
    wall seconds of its phases (cut_selection, shadow_rays, shading,
    shaft_culling); `shafts_tested`, `shafts_empty` the shafts the lower
    bounds tested and found empty for this batch (set by the worker side,
    workers.py and cluster.py, which own a FullVisibility copy each; in
    threads the shared FullVisibility counts them and these stay 0).
    Tiles add up with `+`."""

    times: PhaseTimes = dataclasses.field(default_factory=PhaseTimes)
    shafts_tested: int = 0
    shafts_empty: int = 0

    def __add__(self, other: "CutStats") -> "CutStats":
        return CutStats(self.times + other.times, self.shafts_tested + other.shafts_tested,
                        self.shafts_empty + other.shafts_empty)


@dataclasses.dataclass
class CutResult:
    """Per shading point of a batch (P,): radiance (P,3) float64, cut_size,
    shadow_rays (int32), error_bound (sum of the cut's error bounds, float64,
    luminance); indirect (P,3) float64: the part of radiance from the VPL
    tree (GROUPS "indirect"), None when the lights hold no VPLs;
    block_size (P,) float: the side in pixels of the block whose cut each
    point used (block cuts), None when every point had its own cut (1);
    stats: the batch's CutStats; light_groups (P,G,3) float64: the part of
    radiance from each light group's trees (LightForest.node_group;
    lightsets.py), None without light groups; shaft_proofs: the shaft
    answers a worker process tested for the tile (shaftcells.ShaftProofs,
    merged into the parent's cache), else None."""

    radiance: np.ndarray
    cut_size: np.ndarray
    shadow_rays: np.ndarray
    error_bound: np.ndarray
    stats: CutStats = dataclasses.field(default_factory=CutStats)
    indirect: np.ndarray | None = None
    block_size: np.ndarray | None = None
    light_groups: np.ndarray | None = None
    shaft_proofs: object = None   # shaftcells.ShaftProofs a worker process tested for this tile (lower bounds)


def group_sums(forest, n_points, pt, node, contrib) -> np.ndarray:
    """(P,G,3) float64: the contributions contrib (E,3) of the pairs (pt,
    node) (E,) summed per point and light group of the node (nodes of no
    group add nothing)."""
    n_groups = forest.n_light_groups
    group = np.take(forest.node_group, node)
    sel = np.flatnonzero(group >= 0)
    slot = np.take(pt, sel).astype(np.int64) * n_groups + np.take(group, sel)
    out = np.zeros((n_points * n_groups, 3))
    for c in range(3):
        out[:, c] = np.bincount(slot, weights=np.take(contrib[:, c], sel), minlength=n_points * n_groups)
    return out.reshape(n_points, n_groups, 3)


# Lazy bounds: a child whose inherited bound (its parent's bound times the
# intensity ratio, an upper bound of its own) exceeds LAZY_FACTOR times its
# point's threshold is refined in the next round without a bound of its own,
# for up to LAZY_DEPTH levels below the last node bounded exactly (deeper,
# the inherited bound has lost the geometric terms' tightening and would
# refine nodes that meet the threshold): exact bounds then decide only for
# the few children near the threshold. Not below oriented nodes: a child's
# cone often culls what its parent's does not, and lazy children would be
# refined instead. What it saves: docs/PERFORMANCE.md, "Lazy bounds".
LAZY_FACTOR = np.float32(2.0)
LAZY_DEPTH = 2


def root_entries(owners: np.ndarray, roots) -> tuple:
    """Step 1 of every cut: (owner (E,), node (E,) int32), the root of every
    light tree for each owner (owners (O,) sorted: the entries stay sorted)."""
    return np.repeat(owners, len(roots)), np.tile(roots, owners.size).astype(np.int32)


def floored(estimate: np.ndarray, floor) -> np.ndarray:
    """The estimate under Walter's threshold: max(estimate, floor), the
    floor of error_floor.py (0: none); floor a float or (O,) per owner
    (secondary points' shares of their pixel, pixel_threshold.py)."""
    if np.ndim(floor):
        return np.maximum(estimate, floor)
    return np.maximum(estimate, floor) if floor > 0 else estimate


def cut_threshold(error: float, estimate: np.ndarray, floor: float) -> np.ndarray:
    """(O,) float32 threshold of each cut owner: Walter's criterion (2005,
    eq. 3 with Weber's law) with an absolute floor (error_floor.py),
    threshold = error * max(estimate, floor)."""
    return (error * floored(estimate, floor)).astype(np.float32)


def recheck_thresholds(threshold: np.ndarray, parked_count: np.ndarray, max_cut: int) -> np.ndarray:
    """The thresholds parked nodes are checked against once the frontier is
    empty: an owner whose estimate dropped since a node was parked has it
    refined after all; an owner whose cut is full is done (inf)."""
    return np.where(parked_count < max_cut, threshold, np.float32(np.inf))


def lazy_depth_next(parent_depth: np.ndarray, parent_err: np.ndarray, lazy_ok) -> np.ndarray:
    """The lazy depth children get if lazy (LAZY_FACTOR): their parent's + 1,
    0 when the parent is LAZY_DEPTH levels below its last own bound, when
    its bound is infinite (x inside its box: the inherited bound says
    nothing) or below nodes where lazy bounds are not allowed (lazy_ok 0:
    oriented nodes, RefineTables.children column 6)."""
    d_next = parent_depth + parent_depth.dtype.type(1)
    d_next *= (d_next <= LAZY_DEPTH) & (parent_err < np.inf)
    d_next *= lazy_ok
    return d_next


def lazy_thresholds(threshold: np.ndarray) -> np.ndarray:
    """Above these (LAZY_FACTOR x the threshold) an inherited bound is
    refined again on itself, without an exact bound."""
    return threshold * LAZY_FACTOR


class CutRefinement:
    """The refinement skeleton shared by per-point cuts (lightcuts.PointCuts)
    and block cuts (blockcuts.BlockCuts): `run` is the loop of the module
    docstring, written once; a strategy holds its cuts' store (records per
    point, parallel arrays per block) and implements its steps:

    start()               the cuts at the roots, gathered and bounded
    thresholds() -> (O,)  float32 threshold per cut owner (cut_threshold)
    frontier() -> (owner (E,), bound (E,)) of the frontier's entries
    cut_sizes() -> (cut (O,), in_frontier (O,)) nodes per owner
    parked_counts() -> (O,) parked nodes per owner
    pull(recheck) -> bool the parked entries above recheck (O,) back into
                          the frontier, bounded exactly; False: none
    prove(want, threshold) -> want   (lower bounds; default: none)
    split(want) -> bool   (block cuts: split, the round starts again)
    refine(want)          park ~want, the wanted by their children
    finish() -> CutResult

    Every strategy is timed by self.timer and counts its shadow rays per
    point in self.stats_rays."""

    def __init__(self, forest, scene, tracer, error, max_cut, offset_scale, floor, n_points):
        from .shadow import shadow_offset
        from .timing import PhaseTimer
        self.forest, self.scene, self.tracer = forest, scene, tracer
        self.error, self.floor = error, floor
        self.max_cut = max(int(max_cut), len(forest.roots))
        self.offset_scale = np.float32(shadow_offset(scene) if offset_scale is None else offset_scale)
        self.timer = PhaseTimer()
        self.n_points = n_points
        self.stats_rays = np.zeros(n_points, np.int32)

    def run(self) -> "CutResult":
        if self.n_points == 0:
            z = np.zeros(0)
            return CutResult(np.zeros((0, 3)), z.astype(np.int32), z.astype(np.int32), z,
                             CutStats(self.timer.times), block_size=self.empty_block_size)
        self.start()
        while True:
            threshold = self.thresholds()
            if self.frontier()[0].size == 0:
                with self.timer("cut_selection"):
                    recheck = recheck_thresholds(threshold, self.parked_counts(), self.max_cut)
                if not self.pull(recheck):
                    break
            want = self.prove(self.wanted(threshold), threshold)
            if self.split(want):
                continue
            self.refine(self.budget(want))
        return self.finish()

    empty_block_size = None

    def wanted(self, threshold: np.ndarray) -> np.ndarray:
        """(E,) bool: the frontier's entries whose bound exceeds their
        owner's threshold, in cuts not yet full. Sets self.entry_threshold
        (E,), each entry's owner's threshold."""
        owner, err = self.frontier()
        with self.timer("cut_selection"):
            cut_size, _ = self.cut_sizes()
            thr = np.take(threshold, owner)
            want = err > thr
            if not (cut_size < self.max_cut).all():
                want &= np.take(cut_size, owner) < self.max_cut
        self.entry_threshold = thr
        return want

    def prove(self, want: np.ndarray, threshold: np.ndarray) -> np.ndarray:
        return want

    def split(self, want: np.ndarray) -> bool:
        return False

    def budget(self, want: np.ndarray) -> np.ndarray:
        """want, where an owner wants more refinements than max_cut allows,
        with only its largest bounds kept (limit_to_budget)."""
        owner, err = self.frontier()
        with self.timer("cut_selection"):
            cut_size, in_frontier = self.cut_sizes()
            # (only owners that could exceed max_cut need the budget)
            if want.any() and (cut_size + in_frontier > self.max_cut).any():
                want = limit_to_budget(want, owner, err, self.max_cut - cut_size, cut_size.size)
        return want


def shadowed_pairs(scene, points, pt, kinds, rep, tracer, offset_scale, timer, stats_rays, n_points,
                    known_visible=None):
    """M*G*V (E,3) float32 of lights rep (E,) of kinds (E,) int (or one kind
    index for all) at points pt; one shadow ray per pair with non-zero M*G
    (none where known_visible), counted per point into stats_rays."""
    if np.ndim(kinds) == 0:
        groups = [(int(kinds), None)]
    else:
        counts = np.bincount(kinds, minlength=len(LIGHT_KINDS))
        groups = [(k, None if counts[k] == pt.size else np.flatnonzero(kinds == k))
                  for k in range(len(LIGHT_KINDS)) if counts[k]]
    if len(groups) == 1 and groups[0][1] is None:
        mgv, traced_pt = shadowed_mg(LIGHT_KINDS[groups[0][0]], points, pt, rep, scene, tracer, offset_scale,
                                     timer, known_visible)
        with timer("cut_selection"):
            stats_rays += np.bincount(traced_pt, minlength=n_points).astype(np.int32)
        return mgv
    mgv = np.zeros((pt.size, 3), np.float32)
    for k, sel in groups:
        kv = None if known_visible is None else np.take(known_visible, sel)
        mgv[sel], traced_pt = shadowed_mg(LIGHT_KINDS[k], points, np.take(pt, sel), np.take(rep, sel), scene,
                                          tracer, offset_scale, timer, kv)
        with timer("cut_selection"):
            stats_rays += np.bincount(traced_pt, minlength=n_points).astype(np.int32)
    return mgv


def gather_mgv(forest, scene, points, pt, nodes, tracer, offset_scale, timer, stats_rays, n_points,
                 known_visible=None, counts=None):
    """M*G*V (E,3) float32 of the representatives of `nodes` at points `pt`;
    one shadow ray per pair with non-zero M*G (none where known_visible),
    counted per point into stats_rays. counts (R,) or None: nodes (R,) are
    per entry, entry r's node for its counts[r] consecutive pairs (looked
    up once per entry, then repeated)."""
    if pt.size == 0:
        return np.zeros((0, 3), np.float32)
    with timer("cut_selection"):
        single = forest.refine_tables.single_kind
        kinds = single if single is not None else np.take(forest.kind, nodes)
        rep = np.take(forest.rep, nodes)
        if counts is not None and counts.size != pt.size:  # (all 1: already per pair)
            rep = np.repeat(rep, counts)
            if single is None:
                kinds = np.repeat(kinds, counts)
    return shadowed_pairs(scene, points, pt, kinds, rep, tracer, offset_scale,
                          timer, stats_rays, n_points, known_visible)


def _bound_codes(forest):
    """(code, kind, min_d2, diffuse_only) of the node codes that need bounds
    (error_bounds); VPLs: clamped G, the diffuse lobe only (shading.eval_mg)."""
    return [(k, kind, 0.0, False) for k, kind in enumerate(LIGHT_KINDS)] + [
        (CODE_VPL, "oriented", forest.vpl_min_d2, True)]


def error_bounds(forest, points, pt, nodes, timer):
    """Luminance error bound (E,) float32 of each (point, node); 0 at leaves
    and where the point does not receive the node's light set (light
    linking: LightForest.receive_mask)."""
    err = _error_bounds(forest, points, pt, nodes, timer)
    receiving = forest.receive_mask(points, pt, nodes)
    return err if receiving is None else np.where(receiving, err, np.float32(0))


def _error_bounds(forest, points, pt, nodes, timer):
    with timer("cut_selection"):
        table, code = forest.bound_tables
        codes = np.take(code, nodes)
        counts = np.bincount(codes, minlength=CODE_VPL + 1)
        err = None
        for k, kind, min_d2, diffuse in _bound_codes(forest):
            if counts[k] == 0:
                continue
            widen = forest.directional_widen if kind == "directional" else 0.0
            if counts[k] == nodes.size:
                return _bounds.error_bound(kind, points, pt, table, nodes, min_d2, diffuse, widen)
            if err is None:
                err = np.zeros(pt.size, np.float32)
            sel = np.flatnonzero(codes == k)
            err[sel] = _bounds.error_bound(kind, points, np.take(pt, sel), table, np.take(nodes, sel),
                                           min_d2, diffuse, widen)
        return err if err is not None else np.zeros(pt.size, np.float32)


def limit_to_budget(want, f_pt, f_err, budget, n_points):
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
