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

import numpy as np

from .cuts import (CutRefinement, CutResult, CutStats, cut_threshold, error_bounds, gather_mgv, group_sums,
                   lazy_depth_next, lazy_thresholds, root_entries, shadowed_pairs)
from .lightforest import LightForest
from .visgrid import apply_invisibility

# Frontier and parked entries are records of 8 four-byte columns (32 bytes:
# numpy's np.take moves such rows with one fixed-size copy, ~2.5x faster per
# entry than 5 gathers of separate arrays): point and node (int32), M*G*V (3
# float32), error bound (float32), proven visible (int32 0/1), lazy depth
# (int32: levels since the error was last bounded for the node itself, 0 if
# it was; see cuts.LAZY_FACTOR).
_PT, _NODE, _MGV, _ERR, _VIS, _LAZY = 0, 1, slice(2, 5), 5, 6, 7
_REC = 8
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

    def group_totals(self, forest) -> np.ndarray:
        """(P,G,3) float64: the radiance of each point's parked entries per
        light group of their nodes (cuts.group_sums; pulled entries add 0)."""
        out = np.zeros((self.n_points, forest.n_light_groups, 3))
        for pt, node, mgv, _ in self._chunks:
            out += group_sums(forest, self.n_points, pt, node, mgv * np.take(forest.intensity, node, axis=0))
        return out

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


# Lower bounds' cost model (PointCuts.prove): a proof is tried only for a
# node whose error bound is above PROOF_MIN_RATIO x the threshold, as
# refining it would cost about err / threshold - 1 refinements (each
# child's bound roughly halves); below, the proof (a lower bound and a
# cache look-up, about one refinement's work) saves less than it costs
# (docs/PERFORMANCE.md, "Lower bounds per surface cell").
PROOF_MIN_RATIO = 2.0
PROOF_EST_SLACK = 1.05   # (float32 rounding of the estimate against the bound)


def _rowdot(a, b):
    """Row-wise dot product of the first 3 columns: (E,>=3), (E,>=3) -> (E,)."""
    out = a[:, 0] * b[:, 0]
    out += a[:, 1] * b[:, 1]
    out += a[:, 2] * b[:, 2]
    return out


def refine_cuts(points, forest: LightForest, scene, tracer, error: float = 0.02,
                max_cut: int = 1000, offset_scale: float | None = None,
                visibility=None, full_visibility=None,
                floor: float = 0.0) -> CutResult:
    """Lightcuts for P shading points (a ShadingPoints batch).

    error: relative error threshold on luminance (Walter 2005: 2%).
    max_cut: the largest cut per point.
    visibility: optional VisibilityGrid (invisible clusters, De Bodt & Dutre
    2008, sec. 3.1).
    full_visibility: optional FullVisibility (lower bounds, ibid.).
    floor: luminance under which the estimate no longer lowers the
    threshold (error_floor.py): threshold = error * max(estimate, floor)."""
    return PointCuts(points, forest, scene, tracer, error, max_cut, offset_scale, visibility,
                     full_visibility, floor).run()


class PointCuts(CutRefinement):
    """A cut per shading point (the owner of a cut is a point): the steps of
    cuts.CutRefinement on a frontier of records (_records), sorted by point,
    and a _ParkedCuts store. The running estimate per point is in
    luminance, for the threshold only (float64); the radiance is summed
    over the final cut (_ParkedCuts.totals)."""

    def __init__(self, points, forest, scene, tracer, error=0.02, max_cut=1000, offset_scale=None,
                 visibility=None, full_visibility=None, floor=0.0):
        super().__init__(forest, scene, tracer, error, max_cut, offset_scale, floor, points.position.shape[0])
        self.points = points
        self.visibility, self.full_visibility = visibility, full_visibility
        self.tables = forest.refine_tables
        self.shaft_groups = None  # (full_visibility: this batch's groups and proofs, made on first use)

    def _bound(self, f_err, f_pt, f_node):
        """f_err (E,) (a frontier column or an array) set to the exact error
        bounds of (f_pt, f_node), invisible clusters at 0."""
        f_err[:] = error_bounds(self.forest, self.points, f_pt, f_node, self.timer)
        self._invisible(f_err, f_pt, f_node)

    def _invisible(self, f_err, f_pt, f_node):
        if self.point_cell is not None:
            cell = self.point_cell[f_pt]
            known = np.flatnonzero(cell >= 0)  # (nothing is invisible from cell -1: those entries skipped)
            if known.size:
                e = f_err[known]
                apply_invisibility(e, self.visibility, cell[known], f_node[known])
                f_err[known] = e

    def start(self):
        timer, points, forest, n = self.timer, self.points, self.forest, self.n_points
        # Step 1: the cut of every point starts with the root of every tree.
        with timer("cut_selection"):
            f_pt, f_node = root_entries(np.arange(n, dtype=np.int32), forest.roots)
        f_mgv = gather_mgv(forest, self.scene, points, f_pt, f_node, self.tracer, self.offset_scale, timer,
                           self.stats_rays, n)
        self.point_cell = self.visibility.cell_of(points.position) if self.visibility is not None else None
        if self.point_cell is not None and not (self.point_cell >= 0).any():
            self.point_cell = None  # (no point in a cell of the grid: no lookup)
        f_err = error_bounds(forest, points, f_pt, f_node, timer)
        self._invisible(f_err, f_pt, f_node)
        with timer("cut_selection"):
            self.estimate = np.bincount(f_pt, weights=_rowdot(f_mgv, np.take(self.tables.ilum, f_node, axis=0)),
                                        minlength=n)
            self.front = _records(f_pt, f_node, f_mgv, f_err)  # the frontier, sorted by point
            self.parked = _ParkedCuts(n)
            # cut size = roots + refinements; nodes in the frontier per point
            self.cut_size = np.full(n, len(forest.roots), np.int32)
            self.in_frontier = np.bincount(f_pt, minlength=n).astype(np.int32)

    def thresholds(self):
        with self.timer("cut_selection"):
            return cut_threshold(self.error, self.estimate, self.floor)

    def frontier(self):
        return self.front.view(np.int32)[:, _PT], self.front[:, _ERR]

    def cut_sizes(self):
        return self.cut_size, self.in_frontier

    def parked_counts(self):
        return self.parked.live

    def pull(self, recheck):
        """Converged for the frontier: the parked nodes of points whose
        estimate dropped since they were parked, bounded exactly again
        (their bounds may be inherited, looser)."""
        with self.timer("cut_selection"):
            if not (self.parked.max_err > recheck).any():
                return False
            front = self.parked.pull(recheck)
            front_i = front.view(np.int32)
            front_i[:, _VIS] = 0  # (parking forgets the proof; safe)
            self.in_frontier = np.bincount(front_i[:, _PT], minlength=self.n_points).astype(np.int32)
            self.front = front
        self._bound(front[:, _ERR], front_i[:, _PT], front_i[:, _NODE])
        return True

    def prove(self, want, threshold):
        """Lower bounds (De Bodt & Dutre 2008, sec. 3.1): nodes whose lower
        bound would make refining them unnecessary, (upper - lower) <=
        threshold, proven fully visible by an empty shaft are kept with
        that error instead."""
        fv = self.full_visibility
        if fv is None or not want.any():
            return want
        front, forest, points = self.front, self.forest, self.points
        front_i = front.view(np.int32)
        f_pt, f_node, f_err = front_i[:, _PT], front_i[:, _NODE], front[:, _ERR]
        with self.timer("shaft_culling"):
            if self.shaft_groups is None:
                self.shaft_groups = fv.shaft_groups(points)
            # (entry_threshold: each entry's threshold, set by wanted())
            cand = np.flatnonzero(want & (f_err > PROOF_MIN_RATIO * self.entry_threshold))
            ok = (np.take(front_i[:, _VIS], cand) == 0) & (np.take(forest.kind, np.take(f_node, cand)) < 2)
            cand = cand[ok]
            # A proof can only settle the node when err - lb <= threshold,
            # and lb <= the representative's unshadowed contribution, which
            # for a visible representative is its estimate M*G*V . I: a
            # cheap filter before the lower bounds (a filter only: the
            # proof and the bound below stay exact).
            thr = np.take(threshold, np.take(f_pt, cand))
            err = np.take(f_err, cand)
            est = _rowdot(np.take(front[:, _MGV], cand, axis=0), np.take(self.tables.ilum, f_node[cand], axis=0))
            cand = cand[(est > 0) & (err - PROOF_EST_SLACK * est <= thr)]
            state = fv.cell_state(self.shaft_groups, f_pt[cand], f_node[cand])
            if state is not None:   # (pairs the cache says are never proven: no bound)
                keep = state != 0
                cand, state = cand[keep], state[keep]
            lb = fv.lower_errors(forest, points, f_pt[cand], f_node[cand])
            # An occluded representative (M*G*V = 0 while lb > 0) has a
            # blocked shadow ray inside the shaft: not empty, no test.
            useful = ((lb > 0) & (f_err[cand] - lb <= threshold[f_pt[cand]])
                      & (np.take(front[:, _MGV], cand, axis=0) > 0).any(axis=1))
            test, lb = cand[useful], lb[useful]
            fv.bound_pairs += int(cand.size)
            if test.size:
                if state is not None and not (state[useful] == 2).any():
                    empty = state[useful] == 1
                else:
                    empty = fv.prove(forest, self.shaft_groups, f_pt[test], f_node[test])
                proven = test[empty]
                fv.proofs += int(proven.size)
                front_i[proven, _VIS] = 1
                f_err[proven] = np.maximum(f_err[proven] - lb[empty], 0)
                want[proven] = False
        return want

    def refine(self, want):
        """Park the entries not wanted; replace the wanted by their two
        children: the shared child keeps M*G*V, the other needs a ray."""
        timer, n = self.timer, self.n_points
        with timer("cut_selection"):
            keep = np.flatnonzero(~want)
            want = np.flatnonzero(want)
            if keep.size:
                self.parked.park(self.front if want.size == 0 else np.take(self.front, keep, axis=0))
            if want.size == 0:
                self.front = self.front[:0]
                self.in_frontier[:] = 0
                return
            parent = np.take(self.front, want, axis=0)
            parent_i = parent.view(np.int32)
            c_pt = np.ascontiguousarray(parent_i[:, _PT])
            c_thr = np.take(self.entry_threshold, want)
            # shared child, other child, bound ratios, other's rep and kind
            ch = np.take(self.tables.children, parent_i[:, _NODE], axis=0)
            kinds = self.tables.single_kind if self.tables.single_kind is not None else ch[:, 5]
            c_vis = parent_i[:, _VIS] != 0 if self.full_visibility is not None else None
            if c_vis is not None and not c_vis.any():
                # (prove() keeps a proven node out of the refined set and
                # pull() forgets proofs, so this is the usual case: none of
                # the passes for proven parents below, as without lower bounds)
                c_vis = None
        o_mgv = shadowed_pairs(self.scene, self.points, c_pt, kinds, ch[:, 4], self.tracer, self.offset_scale,
                               timer, self.stats_rays, n, c_vis)
        with timer("cut_selection"):
            # Estimate update: parent's estimate -> sum of the children's
            # (the shared child has the parent's M*G*V).
            delta = o_mgv - parent[:, _MGV]
            self.estimate += np.bincount(c_pt, weights=_rowdot(delta, np.take(self.tables.ilum, ch[:, 1], axis=0)),
                                         minlength=n)
            refined = np.bincount(c_pt, minlength=n).astype(np.int32)
            self.cut_size += refined
            np.multiply(refined, 2, out=self.in_frontier)
            front, exact = self._children(parent, c_pt, c_thr, ch, o_mgv, c_vis)
            self.front = front
            front_i = front.view(np.int32)
            f_pt, f_node, f_err = front_i[:, _PT], front_i[:, _NODE], front[:, _ERR]
        if exact.size:
            # (fancy indexing: np.take would first copy the strided columns whole)
            f_err[exact] = error_bounds(self.forest, self.points, f_pt[exact], f_node[exact], timer)
        self._invisible(f_err, f_pt, f_node)
        if c_vis is not None:
            f_vis = front_i[:, _VIS] != 0
            if f_vis.any():
                with timer("shaft_culling"):
                    v = np.flatnonzero(f_vis)
                    f_err[v] = np.maximum(f_err[v] - self.full_visibility.lower_errors(
                        self.forest, self.points, f_pt[v], f_node[v]), 0)

    def _children(self, parent, c_pt, c_thr, ch, o_mgv, c_vis):
        """The new frontier (2W, _REC) records: the two children of every
        refined node, in point order, with inherited bounds and lazy
        depths; and the rows that need an exact bound. Written column by
        column (1-D strided loops) in blocks of _BLOCK parents, so that a
        block of records stays in cache while its columns are filled."""
        parent_i = parent.view(np.int32)
        w = parent.shape[0]
        front = np.zeros((w, 2, _REC), np.float32)  # (zero pages: vis needs no write without lower bounds)
        settled = np.empty((w, 2), bool)
        ch_f = ch.view(np.float32)
        lazy_thr = lazy_thresholds(c_thr)
        for a in range(0, w, _BLOCK):
            b = min(a + _BLOCK, w)
            blk, blk_i = front[a:b], front[a:b].view(np.int32)
            par, par_i = parent[a:b], parent_i[a:b]
            d_next = lazy_depth_next(par_i[:, _LAZY], par[:, _ERR], ch[a:b, 6])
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
                with np.errstate(invalid="ignore"):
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
        full = np.take(self.cut_size, c_pt) >= self.max_cut
        if full.any():
            unsettled &= ~full[:, None]
        exact = np.flatnonzero(unsettled.reshape(-1) & (lazy.reshape(-1) == 0))
        return front.reshape(2 * w, _REC), exact

    def finish(self):
        with self.timer("shading"):
            # Final radiance from the final cut: sum of M*G*V * I over its nodes.
            radiance, err_sum, indirect = self.parked.totals(self.forest.intensity,
                                                             self.forest.group if self.forest.has_indirect else None)
            light_groups = self.parked.group_totals(self.forest) if self.forest.n_light_groups else None
        return CutResult(radiance, self.parked.live.copy(), self.stats_rays, err_sum, CutStats(self.timer.times),
                         indirect, light_groups=light_groups)
