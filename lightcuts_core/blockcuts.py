"""Coherent block cuts (De Bodt & Dutre 2008, sec. 3.2).

The image is split into blocks (4x4 pixels by default). One cut serves
every shading point of a block: a node's error bound is computed once for the
whole block (``group_upper_bound_mg``: a bound over the block's box of
positions and cones of normals and mirror directions) and the block's cut is
refined until every node's bound is at most ``error`` times the *smallest*
estimate among the block's points, each divided by the point's material
scale s_p <= 1 (its albedo's share of the block's largest, _material_scale:
s_p times the block bound bounds the point), so Walter's criterion holds at
every point and a textured block's threshold follows its irradiance, not
its darkest texel.
Every point still evaluates every node of its cut with its own shading and
shadow ray, so the error guarantee of Lightcuts is kept (unlike Walter's
reconstruction cuts). A block that is no longer coherent -- while still
refining, its darkest point's estimate (over s_p) is below ``coherence`` times its mean
(its threshold would be set by that point for all the others), or its cut
reached ``split_cut`` nodes -- is split into its 4 quadrants, down to single
pixels. The quadrants inherit its cut and its block bounds (a bound over a
block holds for any subset of its points); only the nodes that the
quadrant's own threshold cannot settle with the inherited bound are bounded
again for the quadrant, as plain Lightcuts bounds a child by its parent's
bound times the intensity ratio (``LightForest.parent_ratio``).

With the visibility grid, a node is invisible from a block when it is
invisible from every grid cell of the block's points (up to BLOCK_CELLS).

Points are processed in Morton (Z) order of their pixel coordinates, so every
quadtree block is a contiguous run of points (where a normal map's ridges
spread a window's normals, its points are grouped by normal instead:
_normal_groups); per-point estimates M*G*V of a
block's cut node live in a pool, block-contiguous, and a quadrant's slice is
a sub-slice of its parent's. Every point's cut sum (its radiance) is kept up
to date at each refinement, exactly in float64 (LightForest.intensity64); its luminance is
the running estimate that sets the thresholds.

The defaults (4x4 blocks, coherence 0.8, split at cut 1000) and what they
cost and save: docs/PERFORMANCE.md, "Extensions" (``make bench-extensions``).
"""

from __future__ import annotations

import threading

import numpy as np

from .bounds import (BOUND_INFLATE, BOX_MARGIN, _cone_frames, soft_group_bound, soft_spot_bound, soft_spot_rows,
                     spot_factor_ub_box, emitter_cos_ub_framed, fresnel_dielectric_ub,
                     distribution_d_bound, fresnel_interval)
from . import cuts as _cuts
from .cuts import (CutRefinement, CutResult, CutStats, cut_threshold, error_bounds, floored, gather_mgv,
                   lazy_depth_next, lazy_thresholds, root_entries)
from .lightforest import LightForest
from .scene import LIGHT_KINDS
from .shading import ggx_table, ggx_terms, luminance

INV_PI = np.float32(1 / np.pi)
INV_2PI = np.float32(0.5 / np.pi)
CONE_DEFLATE = np.float32(1e-5)  # float32 slack on cones measured from the points
LOBE_INFLATE = np.float32(1 + 1e-6)
BLOCK_CELLS = 4  # a block uses the visibility grid if its points lie in at most this many cells

# Columns of the per-block table _Groups.table (G, _G_COLS) float32, one
# np.take of a row per (block, node) pair in group_upper_bound_mg: the
# block's position box, the frames and widened cos/sin of its normal cone
# and of its mirror-direction cone (bounds._cone_frames), the glossy
# exponent range, 1 if any point is glossy, max diffuse and specular albedo.
_G_PMIN, _G_PMAX = slice(0, 3), slice(3, 6)
_G_NFRAME, _G_NCOS, _G_NSIN = slice(6, 15), 15, 16
_G_MFRAME, _G_MCOS, _G_MSIN = slice(17, 26), 26, 27
_G_NMIN, _G_NMAX, _G_GLOSSY = 28, 29, 30
# 1 if any point has a Phong lobe with a specular albedo > 0 (else the block's
# Phong lobe bound is 0 and is not formed)
_G_PHONG = 31
_G_DIFFUSE, _G_SPECULAR = slice(32, 35), slice(35, 38)
# GGX points (shading.ggx_table): 1 if any, their a2 range, the bits 1 <<
# microfacet.DIST_* of their distributions
_G_GGX, _G_AMIN, _G_AMAX, _G_DIST = 40, 41, 42, 43
# and the GGX Fresnel bound over a node (bounds.ggx_fresnel_bound): the cone
# of the points' -wo, the maxima of K (A + 1e-6 (|A| + |B| + |C| + |E|)), K B+,
# K C+ and K (-E)+ per channel, the points' common eta (0 if they differ)
_G_BFRAME, _G_BCOS, _G_BSIN = slice(48, 57), 57, 58
_G_FA, _G_FB, _G_FC, _G_FE, _G_ETA = slice(59, 62), slice(62, 65), slice(65, 68), slice(68, 71), 71
_G_COLS = 72


def _morton2(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Interleave the bits of x, y (< 2^16) into (n,) int64 Morton codes."""
    def spread(v):
        v = v.astype(np.int64) & 0xFFFF
        v = (v | (v << 8)) & 0x00FF00FF
        v = (v | (v << 4)) & 0x0F0F0F0F
        v = (v | (v << 2)) & 0x33333333
        v = (v | (v << 1)) & 0x55555555
        return v
    return spread(x) | (spread(y) << 1)


def _cone_of(vectors: np.ndarray, starts: np.ndarray):
    """Bounding cones (axis (G,3), cos (G,)) of unit vectors (P,3) grouped in
    runs starting at `starts` (sorted): axis = normalised mean, cos = the
    smallest dot product with it (-1: whole sphere when the mean vanishes)."""
    total = np.add.reduceat(vectors.astype(np.float64), starts, axis=0)
    length = np.linalg.norm(total, axis=1, keepdims=True)
    ok = length[:, 0] > 1e-6
    axis = np.where(ok[:, None], total / np.maximum(length, 1e-30), np.array([0.0, 0.0, 1.0]))
    run_len = np.diff(np.r_[starts, vectors.shape[0]])
    per_point_axis = np.repeat(axis, run_len, axis=0)
    dots = np.einsum("ij,ij->i", vectors.astype(np.float64), per_point_axis)
    cos = np.minimum.reduceat(dots, starts) - CONE_DEFLATE
    cos = np.where(ok, cos, -2.0)
    return axis.astype(np.float32), np.clip(cos, -2.0, 1.0).astype(np.float32)


class _Groups:
    """Blocks of shading points (G grows as blocks split). Per group g:
    start/end (point range in Morton order), level (block side 2^level),
    code (Morton prefix), and in table the block's position box, normal
    cone, mirror cone, max diffuse/specular albedo and glossy exponent range
    (zeros for a block of one point, which is bounded as that point)."""

    def __init__(self, points, morton, point_cell=None):
        self.points = points
        self.point_cell = point_cell
        self.morton = morton
        self.start = np.zeros(0, np.int64)
        self.end = np.zeros(0, np.int64)
        self.level = np.zeros(0, np.int32)
        self.code = np.zeros(0, np.int64)
        self.active = np.zeros(0, bool)
        self.geom = {}  # "cells" (G, BLOCK_CELLS) with the visibility grid
        self.table = np.zeros((0, _G_COLS), np.float32)
        # (P,) float32: each point's material scale in its (active) block,
        # _material_scale; 1 for a block of one point
        self.scale = np.ones(points.position.shape[0], np.float32)

    def add(self, start, end, level, code):
        """Append groups; returns their ids."""
        first = self.start.size
        self.start = np.r_[self.start, start]
        self.end = np.r_[self.end, end]
        self.level = np.r_[self.level, level].astype(np.int32)
        self.code = np.r_[self.code, code]
        self.active = np.r_[self.active, np.ones(len(start), bool)]
        self._geometry(np.asarray(start), np.asarray(end))
        return np.arange(first, self.start.size)

    def _geometry(self, start, end):
        t = np.zeros((start.size, _G_COLS), np.float32)
        # (a block of one point is bounded as that point, bounds.error_bound
        # in _group_errors: its row is never read and stays 0)
        multi = np.flatnonzero(end - start > 1)
        rep, within = _expand(start, end - start)
        idx = start[rep] + within
        if multi.size:
            t[multi] = self._rows(start[multi], end[multi])
        self.scale[idx] = _material_scale(self.points, idx, t[rep], (end - start)[rep] == 1)
        self.table = np.concatenate([self.table, t])
        if self.point_cell is not None:
            rep, within = _expand(start, end - start)
            cells = _block_cells(self.point_cell[start[rep] + within], rep, start.size)
            self.geom["cells"] = np.concatenate([self.geom["cells"], cells]) if "cells" in self.geom else cells

    def _rows(self, start, end):
        """Rows (G, _G_COLS) of _Groups.table for the blocks [start, end)."""
        p = self.points
        # The blocks' points, gathered in order (ranges may not cover all).
        rep, within = _expand(start, end - start)
        idx = start[rep] + within
        run = np.r_[0, np.cumsum(end - start)[:-1]]
        pos = p.position[idx]
        t = np.zeros((start.size, _G_COLS), np.float32)
        t[:, _G_PMIN] = np.minimum.reduceat(pos, run, axis=0)
        t[:, _G_PMAX] = np.maximum.reduceat(pos, run, axis=0)
        t[:, _G_DIFFUSE] = np.maximum.reduceat(p.diffuse[idx], run, axis=0)
        t[:, _G_SPECULAR] = np.maximum.reduceat(p.specular[idx], run, axis=0)
        for vectors, frame_cols, cos_col, sin_col in ((p.normal, _G_NFRAME, _G_NCOS, _G_NSIN),
                                                      (p.mirror, _G_MFRAME, _G_MCOS, _G_MSIN)):
            frame, cos_b, sin_b = _cone_frames(*_cone_of(vectors[idx], run))
            t[:, frame_cols] = frame.reshape(-1, 9)
            t[:, cos_col] = cos_b
            t[:, sin_col] = sin_b
        glossy = p.phong[idx]
        ggx = p.ggx_lobe
        if ggx is not None and ggx[idx].any():
            # (the Phong columns over the Phong points only)
            spec = np.where(glossy[:, None], p.specular[idx], 0)
            t[:, _G_SPECULAR] = np.maximum.reduceat(spec, run, axis=0)
            gg = ggx[idx]
            gt = ggx_table(p)[idx]
            t[:, _G_GGX] = np.maximum.reduceat(gg, run)
            t[:, _G_AMIN] = np.minimum.reduceat(np.where(gg, gt[:, 0], np.inf), run)
            t[:, _G_AMAX] = np.maximum.reduceat(np.where(gg, gt[:, 0], 0), run)
            t[:, _G_AMIN] = np.where(np.isinf(t[:, _G_AMIN]), 0, t[:, _G_AMIN])
            t[:, _G_DIST] = np.bitwise_or.reduceat(np.where(gg, 1 << gt[:, 23].astype(np.int64), 0), run)
            # the Fresnel bound's coefficients (K >= 0 folded in)
            kk = np.where(gg, gt[:, 16], 0)[:, None]
            a, b, c, e = gt[:, 2:5], gt[:, 5:8], gt[:, 8:11], gt[:, 11:14]
            fa = kk * (a + np.float32(1e-6) * (np.abs(a) + np.abs(b) + np.abs(c) + np.abs(e)))
            fa = np.maximum.reduceat(np.where(gg[:, None], fa, -np.inf), run, axis=0)
            t[:, _G_FA] = np.where(np.isinf(fa), 0, fa)
            t[:, _G_FB] = np.maximum.reduceat(kk * np.maximum(b, 0), run, axis=0)
            t[:, _G_FC] = np.maximum.reduceat(kk * np.maximum(c, 0), run, axis=0)
            t[:, _G_FE] = np.maximum.reduceat(kk * np.maximum(-e, 0), run, axis=0)
            e_lo = np.minimum.reduceat(np.where(gg, gt[:, 1], np.inf), run)
            e_hi = np.maximum.reduceat(np.where(gg, gt[:, 1], -np.inf), run)
            t[:, _G_ETA] = np.where(e_lo == e_hi, e_hi, 0)
            frame, cos_b, sin_b = _cone_frames(*_cone_of(-p.wo[idx], run))
            t[:, _G_BFRAME] = frame.reshape(-1, 9)
            t[:, _G_BCOS] = cos_b
            t[:, _G_BSIN] = sin_b
        expo = p.exponent[idx]
        n_min = np.minimum.reduceat(np.where(glossy, expo, np.inf), run)
        t[:, _G_NMIN] = np.where(np.isinf(n_min), 0, n_min)
        t[:, _G_NMAX] = np.maximum.reduceat(np.where(glossy, expo, 0), run)
        t[:, _G_PHONG] = t[:, _G_SPECULAR].max(axis=1) > 0
        t[:, _G_GLOSSY] = (t[:, _G_PHONG] > 0) | (t[:, _G_GGX] > 0)
        return t


# A point's material scale s_p is rounded up by this factor (float32 quotients).
SCALE_INFLATE = np.float32(1 + 1e-6)


def _material_scale(points, idx, rows, single):
    """(N,) float32 material scale s_p of the points idx (N,) in their
    blocks (rows (N, _G_COLS) their blocks' table rows; single (N,) bool:
    a block of one point, s = 1): the smallest s with rho_d(p) <= s max
    rho_d and, for a Phong point, rho_s(p) <= s max rho_s over the block,
    per channel (0 / 0 = 0); 1 for a GGX point (its Fresnel bound's
    coefficients are not scaled).

    A block's bound of a node is linear in the block's maximum albedos with
    non-negative factors (group_upper_bound_mg: max rho_d / pi times the
    receiver cosine's and G's bounds, plus max rho_s times the lobe's), so
    s_p times it bounds M*G at p; Walter's criterion at every point of the
    block, s_p bound <= error * L_p, is bound <= error * min_p(L_p / s_p)
    (BlockCuts.thresholds): a textured block's threshold is set by its
    darkest irradiance, not by its darkest texel against its brightest."""
    def ratio(values, col):
        top = rows[:, col]
        return np.max(np.divide(values, top, out=np.zeros_like(values), where=top > 0), axis=1)
    s = ratio(np.take(points.diffuse, idx, axis=0), _G_DIFFUSE)
    phong = np.take(points.phong, idx)
    if phong.any():
        s = np.maximum(s, np.where(phong, ratio(np.take(points.specular, idx, axis=0), _G_SPECULAR), 0))
    if points.ggx_lobe is not None:
        s[np.take(points.ggx_lobe, idx)] = 1
    s = np.minimum(s * SCALE_INFLATE, 1)
    s[single] = 1
    return s.astype(np.float32)


# A window of four blocks whose shading normals spread wider than this (its
# normals' bounding cone's half-angle) is grouped by normal (_normal_groups).
NORMAL_GROUP_DEG = 8.0


def _normal_groups(morton, normal, top):
    """The blocks of a ridged or bumped surface grouped by normal instead
    of by pixel: (codes (P,) int64 ascending, regroup (P,) the permutation
    of the points) for points with sorted Morton codes morton (P,) of their
    pixels and shading normals normal (P,3), blocks of side 2^top (top >= 1).

    Each window of four blocks (side 2^(top+1): the units morton >> shift,
    shift = 2 (top + 1)) of more than 4 points whose normals' cone
    (_cone_of) is wider than NORMAL_GROUP_DEG -- a normal map's ridges, a
    room's edges and corners, a curved object -- gets its points ordered by
    their normal's offset along the main axis of the normals' spread (the
    principal axis of their components in the plane normal to the cone's
    axis), cut in four blocks of that order, each block in Morton order,
    and codes that are the window's followed by the point's rank in that
    order (scaled to the window's 2^shift codes: its top 2 bits are the
    block) (session 11); other windows keep their codes and order. A
    block's bounds are over its points whichever they are (box, cones,
    albedos), so the grouping changes cuts, not the guarantee.

    Why (docs/PERFORMANCE.md, "Per-hit materials' cost"; docs/MATERIALS.md,
    "Cost"): a normal map's ridges every few pixels widen every 4x4 block's
    normal cone to their full tilt and spread its points' estimates, so its
    cut refines to the darkest point's threshold under a loose bound.
    Grouped by normal, each block's points spread about a quarter as wide.
    (Blocks started as their four quarters grouped by normal were measured
    and lost: docs/MATERIALS.md, "Cost".)"""
    shift = 2 * (top + 1)
    n_points = morton.size
    window = morton >> shift
    w_start = np.flatnonzero(np.r_[True, window[1:] != window[:-1]])
    counts = np.diff(np.r_[w_start, n_points])
    axis, cos = _cone_of(normal, w_start)
    wide = (cos < np.float32(np.cos(np.radians(NORMAL_GROUP_DEG)))) & (counts > 4)
    if not wide.any():
        return morton, np.arange(n_points)
    w_of = np.repeat(np.arange(w_start.size), counts)
    # the normals' components (x, y) in a frame (t1, t2) normal to the cone's axis
    a = axis.astype(np.float64)
    helper = np.where((np.abs(a[:, 0]) < 0.9)[:, None], np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    t1 = np.cross(a, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(a, t1)
    nn = normal.astype(np.float64)
    x = np.einsum("ij,ij->i", nn, t1[w_of])
    y = np.einsum("ij,ij->i", nn, t2[w_of])
    x -= (np.add.reduceat(x, w_start) / counts)[w_of]
    y -= (np.add.reduceat(y, w_start) / counts)[w_of]
    # principal axis at angle theta: tan(2 theta) = 2 Sxy / (Sxx - Syy)
    theta = 0.5 * np.arctan2(2 * np.add.reduceat(x * y, w_start),
                             np.add.reduceat(x * x, w_start) - np.add.reduceat(y * y, w_start))
    key = np.where(wide[w_of], x * np.cos(theta)[w_of] + y * np.sin(theta)[w_of], 0.0)
    index = np.arange(n_points)
    by_key = np.lexsort((index, key, w_of))
    rank = index - np.repeat(w_start, counts)  # (rank of by_key[i] in its window's key order)
    quarter = np.empty(n_points, np.int64)
    quarter[by_key] = (rank * 4) // counts[w_of]
    # (narrow windows: quarter 0, their points stay in Morton order)
    regroup = np.lexsort((index, np.where(wide[w_of], quarter, 0), w_of))
    scaled_rank = (rank << shift) // counts[w_of]  # (< 2^shift; its top 2 bits = the quarter)
    codes = np.where(wide[w_of], (window << shift) | scaled_rank, morton[regroup])
    return codes, regroup




def _block_cells(cell, run, n_runs):
    """(G, BLOCK_CELLS) int32: the distinct visibility-grid cells of the
    points of each run (cell (N,) per point, run (N,) its run), padded with
    the run's first cell; all -1 (nothing is invisible) for a run with more
    distinct cells than BLOCK_CELLS."""
    order = np.lexsort((cell, run))
    r, c = run[order], cell[order]
    first = np.r_[True, (r[1:] != r[:-1]) | (c[1:] != c[:-1])]
    r, c = r[first], c[first]
    n_distinct = np.bincount(r, minlength=n_runs)
    rank = np.arange(r.size) - np.r_[0, np.cumsum(n_distinct)[:-1]][r]
    out = np.full((n_runs, BLOCK_CELLS), -1, np.int32)
    keep = rank < BLOCK_CELLS
    out[r[keep], rank[keep]] = c[keep]
    pad = np.arange(BLOCK_CELLS)[None, :] >= n_distinct[:, None]
    out = np.where(pad, out[:, :1], out)
    out[n_distinct > BLOCK_CELLS] = -1
    return out


def _block_invisibility(err, grid, groups, g, nodes):
    """apply_invisibility for blocks: a node is invisible from a block when
    it is from every cell its points lie in (err (E,) set to 0 in place)."""
    cells = groups.geom["cells"]
    # only the blocks whose cells are all known can be invisible: column 0 is
    # the smallest of a block's cells (_block_cells), -1 if one point has none
    sel = np.flatnonzero(np.take(cells[:, 0], g) >= 0)
    if sel.size == 0:
        return err
    g_sel, n_sel = np.take(g, sel), np.take(nodes, sel)
    inv = np.flatnonzero(grid.invisible(cells[g_sel, 0], n_sel))
    for j in range(1, BLOCK_CELLS):  # a loop over a block's cells (<= BLOCK_CELLS)
        if inv.size == 0:
            break
        inv = inv[grid.invisible(cells[g_sel[inv], j], n_sel[inv])]
    err[sel[inv]] = 0
    return err


def _row_sum(a):
    """(R,3) -> (R,): a[:,0] + a[:,1] + a[:,2], in that order (as numpy's
    sum over an axis of 3 adds them; column adds avoid its slow reduction
    over a short axis)."""
    out = a[:, 0] + a[:, 1]
    out += a[:, 2]
    return out


def _soft_inside_groups(ub, rows, soft_rows, node_cone, terms=None) -> None:
    """ub (R,3) for the (block, node) pairs whose block's box of points
    comes within the map radius of the box of the node's Soft Falloff
    centres (soft_rows (R,15), sphere_lights.node_soft_balls; node_cone
    (R,11) the nodes' bounds.NodeTable.cone rows): the max with the bound
    of the disk's pairs, or that bound alone where every pair is the
    disk's (bounds.soft_group_bound: the nodes' sectors of disk images, G
    <= d / (4 t_min^3), the spot's cone), times the block's material bound
    over the vectors to the disk points; before that, for every pair of a
    node of one spot's lights (bounds.soft_spot_rows), ub times the spot's
    cone over the block's box."""
    sp = soft_spot_rows(soft_rows)
    if sp.size:
        # a node of one spot's lights: its usual bound times the spot's cone over the block's box
        # (bounds.soft_spot_rows), x the box's centre, the disk points' ball widened by its half-diagonal
        r = np.take(rows, sp, axis=0)
        lo, hi = r[:, _G_PMIN].astype(np.float64), r[:, _G_PMAX].astype(np.float64)
        half = np.sqrt(np.einsum("ij,ij->i", hi - lo, hi - lo)) * 0.5 * (1 + 1e-6)
        f = soft_spot_bound((lo + hi) * 0.5, np.take(soft_rows, sp, axis=0), half)
        with np.errstate(invalid="ignore"):
            v = ub[sp] * f[:, None]
        ub[sp] = np.where(np.isnan(v), np.float32(np.inf), v)
    part = soft_group_bound(rows[:, _G_PMIN], rows[:, _G_PMAX], soft_rows, node_cone[:, 6:9], node_cone[:, 9])
    if part is None:
        return
    sel, wi_lo, wi_hi, g, only = part
    mat = group_upper_bound_mg("directional", np.take(rows, sel, axis=0), wi_lo, wi_hi, terms=terms)
    with np.errstate(invalid="ignore", over="ignore"):
        b = mat * (g.astype(np.float32) * BOUND_INFLATE)[:, None]
    b[mat == 0] = 0
    ub[sel] = np.where(only[:, None], b, np.maximum(ub[sel], b))


def group_upper_bound_mg(kind, rows, bbox_min, bbox_max, node_cone=None, min_d2=None, widen=0.0, terms=None,
                         spot=None):
    """Upper bound (R,3) of M*G over every light of a node and every point of
    a block, for R (block, node box) pairs: rows (R, _G_COLS) the blocks'
    rows of _Groups.table, node_cone (R,11) the nodes' rows of
    bounds.NodeTable.cone (oriented nodes).

    The vectors from the block's points x to the node's lights p lie in the
    box V = [Lmin - Pmax, Lmax - Pmin] (float32 rounding is monotone, so
    eval_mg's p - x lies in it). Cosines against a cone of directions (the
    block's normals, mirror directions, or the node's emitter normals) are
    bounded with the box trick about the cone axis widened by the cone's
    half-angle, as for oriented lights (Walter et al. 2005, sec. 4.1).
    min_d2 (R,) or None: clamped VPL nodes, G uses max(d^2, min_d2).
    terms: (has B, has C, has E) of the blocks' points' GGX Fresnel
    coefficients (shading.ggx_terms of _Groups.points), None = all (see
    _ggx_group_bound). spot (R, bounds.SPOT_COLS) or None: the omni nodes'
    bounds.spot_table rows (bounds.spot_factor_ub_box over V)."""
    r = rows.shape[0]
    if kind == "directional":
        lo, hi = bbox_min, bbox_max  # unit directions towards the lights
    else:
        lo = bbox_min - rows[:, _G_PMAX]
        hi = bbox_max - rows[:, _G_PMIN]
    c = (lo + hi) * np.float32(0.5)
    h = (hi - lo) * np.float32(0.5)
    margin = _row_sum(np.abs(c) + h) * BOX_MARGIN
    # Receiver cosine max(0, dot(n, wi)) for n in the block's normal cone.
    cos_recv = emitter_cos_ub_framed(-c, h, margin, rows[:, _G_NFRAME].reshape(r, 3, 3),
                                     rows[:, _G_NCOS], rows[:, _G_NSIN])
    mat = rows[:, _G_DIFFUSE] * INV_PI
    glossy = np.flatnonzero(rows[:, _G_GLOSSY])
    if glossy.size:
        gr = np.take(rows, glossy, axis=0)
        cos_lobe = emitter_cos_ub_framed(-c[glossy], h[glossy], margin[glossy],
                                         gr[:, _G_MFRAME].reshape(-1, 3, 3), gr[:, _G_MCOS], gr[:, _G_MSIN])
        cos_lobe = np.minimum(cos_lobe * LOBE_INFLATE, 1)
        # (n+2)/(2pi) c^n <= (n_max+2)/(2pi) c^n_min for c <= 1, n in [n_min, n_max];
        # formed for the blocks with a Phong lobe only (elsewhere its specular
        # albedo is 0: + 0 changes no value)
        phong = np.flatnonzero(gr[:, _G_PHONG])
        if phong.size:
            gp = gr if phong.size == glossy.size else np.take(gr, phong, axis=0)
            n_min = gp[:, _G_NMIN]
            if widen > 0:  # (directional lights' widened lobes: bounds._glossy_lobe)
                n_min = n_min / (1 + n_min * np.float32(widen))
            cp = cos_lobe if phong.size == glossy.size else np.take(cos_lobe, phong)
            lobe = (gp[:, _G_NMAX] + 2) * INV_2PI * np.power(cp, n_min)
            sel = glossy if phong.size == glossy.size else np.take(glossy, phong)
            mat[sel] += gp[:, _G_SPECULAR] * lobe[:, None]
    mat *= cos_recv[:, None]
    if glossy.size:
        g2 = np.flatnonzero(gr[:, _G_GGX] > 0)
        if g2.size:
            gs = np.take(glossy, g2)
            mat[gs] += _ggx_group_bound(np.take(gr, g2, axis=0), c[gs], h[gs], margin[gs],
                                        np.take(cos_lobe, g2), widen, terms)
    if kind == "directional":
        return mat * BOUND_INFLATE
    gap = np.maximum(np.maximum(lo, -hi), 0)
    d2 = _row_sum(gap * gap)
    if min_d2 is not None:
        d2 = np.maximum(d2, min_d2)
    inside = d2 <= 0
    geo = np.divide(BOUND_INFLATE, d2, out=np.zeros_like(d2), where=~inside)
    if kind == "oriented":
        geo *= emitter_cos_ub_framed(c, h, margin, node_cone[:, 0:9].reshape(r, 3, 3), node_cone[:, 9],
                                     node_cone[:, 10])
    if spot is not None:
        geo *= spot_factor_ub_box(c, h, margin, spot)
    out = mat * geo[:, None]
    if inside.any():
        out[inside] = np.where(mat[inside] > 0, np.float32(np.inf), np.float32(0))
    return out


def _ggx_group_bound(gq, c, h, margin, cos_lobe, widen=0.0, terms=None):
    """The GGX part (n,3) float32 of the block bound for n (block, node)
    pairs of GGX blocks: gq (n, _G_COLS) their rows, c, h, margin their
    boxes of directions (group_upper_bound_mg), cos_lobe (n,) the bound of
    the cosine to the blocks' mirror cones.

    M <= K F_ub D_ub over the block's a2 range (bounds.ggx_d_bound, the max
    of the block's distributions' bounds, bounds.distribution_d_bound; the
    receiver cosine is in D G2 already); K F_ub <= max K A' + max K B+
    (1-c_lo)^5 + max K C+ F_d_ub + max K (-E)+ g6 (bounds.ggx_fresnel_bound)
    with c_lo over the block's cone of -wo; F_d_ub = 1 unless the points
    share eta. terms (has B, has C, has E; None: all): a term whose
    coefficient is 0 in every point is skipped (its column is 0: + 0
    changes no value), and the cone of -wo is not bounded when no term nor
    an Ashikhmin-Shirley point reads it. Column by column (broadcasting
    (n,1) over (n,3) rows makes numpy loop over rows of 3), the same
    operations per element as
        f = A' + B+ s5; f += C+ fd; f += (-E)+ g6; f = max(f, 0); f * d."""
    from .microfacet import DIST_ASHIKHMIN_SHIRLEY
    has_b, has_c, has_e = (True, True, True) if terms is None else terms
    a_lo = gq[:, _G_AMIN]
    a_hi = gq[:, _G_AMAX] + np.float32(0.5 * widen) if widen > 0 else gq[:, _G_AMAX]
    kinds = gq[:, _G_DIST]
    cos_back = None
    if has_b or has_c or has_e or (kinds.astype(np.int64) & (1 << DIST_ASHIKHMIN_SHIRLEY)).any():
        cos_back = emitter_cos_ub_framed(-c, h, margin, gq[:, _G_BFRAME].reshape(-1, 3, 3),
                                         gq[:, _G_BCOS], gq[:, _G_BSIN])
    # (the max of the D bounds of the block's distributions, bounds.distribution_d_bound)
    d = distribution_d_bound(kinds, cos_lobe, cos_back, a_lo, a_hi)
    if has_b or has_c or has_e:
        c_lo, s5, g6 = fresnel_interval(cos_back)
    fd = fresnel_dielectric_ub(c_lo, gq[:, _G_ETA]) if has_c else None
    n = gq.shape[0]
    out = np.empty((n, 3), np.float32, order="F")
    tmp = np.empty(n, np.float32)
    for k in range(3):
        o = out[:, k]
        a = gq[:, _G_FA.start + k]
        if has_b:
            np.multiply(gq[:, _G_FB.start + k], s5, out=o)
            o += a                                     # A' + B+ s5
        else:
            o[:] = a
        if has_c:
            np.multiply(gq[:, _G_FC.start + k], fd, out=tmp)
            o += tmp                                   # + C+ fd
        if has_e:
            np.multiply(gq[:, _G_FE.start + k], g6, out=tmp)
            o += tmp                                   # + (-E)+ g6
        np.maximum(o, 0, out=o)
        o *= d
    return out


def _group_errors(forest: LightForest, groups: _Groups, g, nodes, timer, visibility=None):
    """Luminance error bound (E,) of each (block, node); 0 at leaves, and 0
    for nodes the visibility grid knows are invisible from the block."""
    err = np.zeros(g.size, np.float32)
    single = (groups.end - groups.start)[g] == 1
    if single.any():
        # A block of one point: the point's own bound (bounds.error_bound).
        one = np.flatnonzero(single)
        err[one] = error_bounds(forest, groups.points, groups.start[g[one]].astype(np.int32),
                                 nodes[one], timer)
        if one.size == g.size:
            if visibility is not None:
                _block_invisibility(err, visibility, groups, g, nodes)
            return err
    with timer("cut_selection"):
        inner = np.flatnonzero(~forest.leaf[nodes] & ~single)
        node_table = forest.bound_tables[0]
        kinds = forest.kind[nodes[inner]]
        terms = ggx_terms(groups.points) if groups.points.ggx_lobe is not None else None
        for k, kind in enumerate(LIGHT_KINDS):
            sel = inner[kinds == k]
            if sel.size == 0:
                continue
            nd = nodes[sel]
            min_d2 = None
            if forest.has_indirect and k == 1:
                min_d2 = np.where(forest.group[nd] == 1, np.float32(forest.vpl_min_d2), np.float32(0))
            node_cone = np.take(node_table.cone, nd, axis=0) if kind == "oriented" else None
            grows = np.take(groups.table, g[sel], axis=0)
            spot = np.take(node_table.spot, nd, axis=0) if kind == "omni" and node_table.spot is not None else None
            ub = group_upper_bound_mg(kind, grows, forest.bbox_min[nd],
                                      forest.bbox_max[nd], node_cone, min_d2,
                                      forest.directional_widen if kind == "directional" else 0.0, terms, spot)
            if kind == "oriented" and forest.soft_ball is not None:
                _soft_inside_groups(ub, grows, np.take(forest.soft_ball, nd, axis=0), node_cone, terms)
            with np.errstate(invalid="ignore"):
                e = luminance(ub * forest.intensity[nd])
            err[sel] = np.where(np.isnan(e), np.inf, e)
        if visibility is not None:
            _block_invisibility(err, visibility, groups, g, nodes)
        # (light linking: 0 where no point of the block receives the node's set)
        receiving = forest.receive_mask_ranges(groups.points, groups.start[g], groups.end[g], nodes)
        if receiving is not None:
            err[~receiving] = 0
    return err


# Per thread, the pool's and the parked entries' arrays of the thread's last
# tile, reused by its next one: new arrays' pages are mapped (and zeroed by
# the kernel) at first touch, ~1,800 page faults per 64x64 tile for the pool
# alone. Their old contents do not matter: every slot or entry is written
# before it is read.
_spare = threading.local()


def _take_spare(name, capacity):
    """The thread's spare arrays `name` (a list) if they hold `capacity`
    elements, else None; taken out of the spare while in use (not shared
    with another tile of the thread)."""
    arrays = getattr(_spare, name, None)
    setattr(_spare, name, None)
    return arrays if arrays is not None and arrays[0].shape[-1] >= capacity else None


def _give_spare(name, arrays):
    setattr(_spare, name, arrays)


def release_spares():
    """Drop the calling thread's spare arrays, for a pass after which the
    thread shades no more tiles: the visibility grid's pilot in the render's
    process, whose tiles run in the workers (its runs of POINT_CHUNK points
    left 123 MiB of pool and parked arrays allocated on the night city at
    960x540: 80 MiB of address space, ~2 MiB resident, as pages are mapped
    at first touch; docs/PERFORMANCE.md). The thread's next tile makes new
    ones."""
    _spare.pool = _spare.parked = None


def spare_bytes():
    """Bytes allocated to the calling thread's spare arrays (0: none kept)."""
    return sum(a.nbytes for name in ("pool", "parked") for a in (getattr(_spare, name, None) or ()))


def _grown(a, size, needed):
    """a with room for `needed` elements along its last axis (doubled at
    least), its first `size` kept."""
    if needed <= a.shape[-1]:
        return a
    out = np.empty(a.shape[:-1] + (max(2 * a.shape[-1], needed),), a.dtype)
    out[..., :size] = a[..., :size]
    return out


class _ParkedBlocks:
    """Block cut nodes that met the criterion when last checked: entries
    (g, node, err, off) appended to growable arrays; a removed entry is only
    marked dead (alive False), so removing copies nothing (rechecks and
    splits used to join and copy every parked entry: 2.4M of them in a
    64x64 tile of deep shadow). count (G,) per block of the live entries is
    kept up to date."""

    # columns g, node, err, off, alive
    _DTYPES = (np.int64, np.int32, np.float32, np.int64, bool)

    def __init__(self, capacity=4096):
        capacity = max(capacity, 16)
        self.cols = _take_spare("parked", capacity) or [np.empty(capacity, dt) for dt in self._DTYPES]
        self.size = 0
        self.count = np.zeros(0, np.int64)

    @property
    def alive(self):
        return self.cols[4]

    def release(self):
        """Hand the arrays to the thread's next tile (this one is done)."""
        _give_spare("parked", self.cols)
        self.cols = None

    def _counts(self, g, sign):
        n = int(g.max()) + 1 if g.size else 0
        if n > self.count.size:
            self.count = np.r_[self.count, np.zeros(n - self.count.size, np.int64)]
        if g.size:
            self.count[:n] += sign * np.bincount(g, minlength=n)

    def counts(self, n_groups):
        if n_groups > self.count.size:
            self.count = np.r_[self.count, np.zeros(n_groups - self.count.size, np.int64)]
        return self.count[:n_groups]

    def add(self, g, node, err, off, rows=None):
        """Append entries; rows (n,) int or None: only those rows of the
        given arrays (gathered straight into the parked arrays)."""
        n = g.size if rows is None else rows.size
        if not n:
            return
        end = self.size + n
        self.cols = [_grown(col, self.size, end) for col in self.cols]
        for col, values in zip(self.cols, (g, node, err, off)):
            if rows is None:
                col[self.size: end] = values
            else:
                np.take(values, rows, out=col[self.size: end], mode="clip")  # (clip: unbuffered; rows are valid)
        self.alive[self.size: end] = True
        self._counts(self.cols[0][self.size: end], 1)
        self.size = end

    def arrays(self):
        """The live entries (g, node, err, off)."""
        live = np.flatnonzero(self.alive[: self.size])
        return tuple(np.take(col, live) for col in self.cols[:4])

    def remove(self, select):
        """Remove and return the live entries for which select(g, node, err)
        is True (called on every entry, dead ones included)."""
        g, node, err = (col[: self.size] for col in self.cols[:3])
        out = select(g, node, err)
        out &= self.alive[: self.size]
        hit = np.flatnonzero(out)
        self.alive[hit] = False
        taken = tuple(np.take(col, hit) for col in self.cols[:4])
        self._counts(taken[0], -1)
        return taken


class _Pool:
    """Growable store of per-point M*G*V, block-contiguous: data (3, n)
    float32, a row per channel (contiguous columns for the gathers and the
    cut-sum update).

    Every slot belongs to one cut entry at a time: a refined node hands its
    slots to the child that shares its representative, the other child gets
    new ones, and a split block hands each quadrant its sub-range."""

    def __init__(self, capacity):
        capacity = max(capacity, 16)
        self.data = (_take_spare("pool", capacity) or [np.empty((3, capacity), np.float32)])[0]
        self.size = 0

    def release(self):
        """Hand the buffer to the thread's next tile (this one is done)."""
        _give_spare("pool", [self.data])
        self.data = None

    def append(self, values):
        """Append values (n,3); returns the first slot."""
        n = values.shape[0]
        self.data = _grown(self.data, self.size, self.size + n)
        self.data[:, self.size: self.size + n] = values.T
        self.size += n
        return self.size - n

    def take(self, slots):
        """M*G*V of slots (E,): (3, E), a row per channel (one gather)."""
        return np.take(self.data, slots, axis=1)


def _add_cut_change(radiance, indirect, forest, pt, node, mgv_new, mgv_old=None, counts=None, groups=None):
    """The running sum of every point's cut, sum over the cut of
    M*G*V * I_node (Walter 2005, eq. 2), kept up to date at every
    refinement instead of summed over the final cut: node n replaced by its
    children s (which keeps n's M*G*V) and o adds (M*G*V_o - M*G*V_n) * I_o,
    exactly, because the intensities (LightForest.intensity64) are the
    leaves' float32 intensities summed up the tree in float64, and float32
    M*G*V times them in float64 rounds at 1e-16: no cancellation where a
    shadowed point's cut ends far below its first estimates.

    radiance (P,3) float64 += (mgv_new (E,3) - mgv_old (3,E)) * I_node per
    point pt (E,) (mgv_old None: 0), in float64,
    the 3 channels in one pass each on (3,E) rows. node (E,) per pair, or
    with counts (R,) per entry: entry r's node for its counts[r] consecutive
    pairs (its intensities repeated, not gathered per pair). indirect (P,3)
    or None: += the part whose node is in the indirect (VPL) tree. groups
    (P,G,3) or None: += each light group's part (cuts.group_sums)."""
    intensity64 = forest.intensity64
    n = radiance.shape[0]

    def per_pair(values):
        # (all counts 1, single-pixel blocks: already per pair)
        return values if counts is None or counts.size == pt.size else np.repeat(values, counts, axis=-1)

    new = mgv_new.T  # (3,E): a view of eval_mg's column-major M*G*V
    if mgv_old is None:
        w = new.astype(np.float64, order="C")
    else:
        w = np.subtract(new, mgv_old, dtype=np.float64, order="C")
    w *= per_pair(np.take(intensity64, node, axis=1))
    for c in range(3):
        radiance[:, c] += np.bincount(pt, weights=w[c], minlength=n)
    if indirect is not None:
        sel = np.flatnonzero(per_pair(np.take(forest.group, node) == 1))
        if sel.size:
            pt_sel = np.take(pt, sel)
            for c in range(3):
                indirect[:, c] += np.bincount(pt_sel, weights=np.take(w[c], sel), minlength=n)
    if groups is not None:
        groups += _cuts.group_sums(forest, n, pt, per_pair(node), w.T)


def _expand(start, count):
    """For runs (start (E,), count (E,)): flat (rep (N,), within (N,)) with
    rep the run of each element and within its position in the run."""
    rep = np.repeat(np.arange(start.size), count)
    first = np.r_[0, np.cumsum(count)[:-1]]
    within = np.arange(rep.size) - np.repeat(first, count)
    return rep, within


def _run_min(values, start, end):
    """Min of values over runs [start, end) (non-empty, any order)."""
    padded = np.r_[values, 0]
    idx = np.stack([start, end], axis=1).reshape(-1)
    return np.minimum.reduceat(padded, idx)[::2]


def refine_block_cuts(points, pixel_xy, forest: LightForest, scene, tracer, error: float = 0.02,
                      max_cut: int = 1000, offset_scale: float | None = None, block_size: int = 4,
                      split_cut: int | None = None, coherence: float = 0.8,
                      min_cut_to_judge: int = 16, visibility=None, floor: float = 0.0) -> CutResult:
    """Lightcuts with coherent block cuts for P shading points with pixel
    coordinates pixel_xy (P,2) int. A block still refining is split in 4 when
    its cut reaches split_cut nodes (default 1000), or, once its cut has
    min_cut_to_judge nodes, when its darkest point's estimate is below
    `coherence` times the block's mean. A block whose cut is full (max_cut)
    is done. Returns per-point results in the input order, with
    CutResult.block_size (P,) (the side of the block whose cut each point
    used). floor: luminance under which a block's darkest estimate no
    longer lowers its threshold (error_floor.py):
    threshold = error * max(darkest estimate, floor)."""
    return BlockCuts(points, pixel_xy, forest, scene, tracer, error, max_cut, offset_scale, block_size,
                     split_cut, coherence, min_cut_to_judge, visibility, floor).run()


class BlockCuts(CutRefinement):
    """A cut per block of shading points (the owner of a cut is a block,
    _Groups): the steps of cuts.CutRefinement on parallel arrays of
    frontier entries (e_g block, e_node, e_err block bound, e_off first
    slot of its points' M*G*V in the _Pool, e_lz lazy depth (int8: levels
    since the entry's block bound was last its own, 0: it is; not below
    oriented nodes)) and a _ParkedBlocks store. Every point's cut sum is
    kept up to date (_add_cut_change); its luminance is the running
    estimate. The points are refined in Morton order (self.pts), returned
    in the caller's."""

    empty_block_size = np.zeros(0)

    def __init__(self, points, pixel_xy, forest, scene, tracer, error=0.02, max_cut=1000, offset_scale=None,
                 block_size=4, split_cut=None, coherence=0.8, min_cut_to_judge=16, visibility=None, floor=0.0):
        super().__init__(forest, scene, tracer, error, max_cut, offset_scale, floor, points.position.shape[0])
        self.points, self.pixel_xy, self.block_size = points, pixel_xy, block_size
        self.split_cut = 1000 if split_cut is None else split_cut
        self.coherence, self.min_cut_to_judge, self.visibility = coherence, min_cut_to_judge, visibility

    def _errors(self, g, nodes):
        return _group_errors(self.forest, self.groups, g, nodes, self.timer, self.visibility)

    def start(self):
        timer, forest, n_points = self.timer, self.forest, self.n_points
        with timer("cut_selection"):
            top = max(0, int(np.ceil(np.log2(max(self.block_size, 1)))))
            xy = np.asarray(self.pixel_xy, np.int64)
            morton = _morton2(xy[:, 0], xy[:, 1])
            order = np.argsort(morton, kind="stable")
            morton = morton[order]
            if top > 0:  # (ridged or bumped normals: their blocks grouped by normal)
                morton, regroup = _normal_groups(morton, self.points.normal[order], top)
                order = order[regroup]
            self.order, self.morton = order, morton
            self.pts = pts = self.points.take(order)
            cells = self.visibility.cell_of(pts.position) if self.visibility is not None else None
            if cells is not None and not (cells >= 0).any():
                # no point of the batch in a cell of the grid: nothing is invisible from cell -1,
                # so the batch is refined as without the grid (its lookups skipped)
                self.visibility = cells = None
            self.groups = groups = _Groups(pts, morton, cells)
            code = morton >> (2 * top)
            run_start = np.flatnonzero(np.r_[True, code[1:] != code[:-1]])
            run_end = np.r_[run_start[1:], n_points]
            level = np.full(run_start.size, top)
            gids = groups.add(run_start, run_end, level, np.where(level == 0, morton[run_start], code[run_start]))
            self.point_group = np.repeat(gids, run_end - run_start)
            # (slots per point ~ the cut size; pages are mapped at first touch,
            # so room for 256 costs only what is used; growing copies the pool)
            self.pool = _Pool(n_points * 256)

            # Step 1: every block's cut starts with the root of every tree.
            e_g, e_node = root_entries(gids, forest.roots)
            # Per-point estimates of the roots (one shadow ray each).
            rep_, within = _expand(groups.start[e_g], groups.end[e_g] - groups.start[e_g])
            pt = (groups.start[e_g][rep_] + within).astype(np.int32)
        mgv = gather_mgv(forest, self.scene, pts, pt, e_node[rep_], self.tracer, self.offset_scale, timer,
                         self.stats_rays, n_points)
        with timer("cut_selection"):
            base = self.pool.append(mgv)
            counts = groups.end[e_g] - groups.start[e_g]
            e_off = base + np.r_[0, np.cumsum(counts)[:-1]]
        with timer("shading"):
            # Every point's cut sum (_add_cut_change), RGB; its luminance is the running
            # estimate that sets the thresholds. With VPLs, the indirect part too.
            self.radiance = np.zeros((n_points, 3))
            self.indirect = np.zeros((n_points, 3)) if forest.has_indirect else None
            self.light_groups = np.zeros((n_points, forest.n_light_groups, 3)) if forest.n_light_groups else None
            _add_cut_change(self.radiance, self.indirect, forest, pt, np.take(e_node, rep_), mgv,
                            groups=self.light_groups)
        e_err = self._errors(e_g, e_node)
        e_lz = np.zeros(e_g.size, np.int8)
        self.lazy_ok = forest.refine_tables.children[:, 6] != 0  # (the rule of lightcuts.PointCuts)
        self.parked = _ParkedBlocks(n_points * 256)  # (as the pool: pages are mapped at first touch)
        self._set_frontier(e_g, e_node, e_err, e_off, e_lz)

    def _set_frontier(self, e_g, e_node, e_err, e_off, e_lz):
        self.e_g, self.e_node, self.e_err, self.e_off, self.e_lz = e_g, e_node, e_err, e_off, e_lz

    def thresholds(self):
        """Threshold of a block: error x the smallest estimate of its points
        (so Walter's criterion holds at every point); sets self.uneven, the
        blocks whose darkest point is much darker than their mean (a shadow
        boundary): not coherent, their threshold would be set by that point
        for all the others."""
        groups = self.groups
        with self.timer("cut_selection"):
            self.n_groups = n_groups = groups.start.size
            self.lum = luminance(self.radiance)
            # max(L_p, floor) / s_p: Walter's criterion at every point of a
            # block, s_p bound <= error max(L_p, floor) (_material_scale)
            lum = self._scaled_lum()
            act = np.flatnonzero(groups.active)
            act = act[np.argsort(groups.start[act])]
            threshold = np.full(n_groups, np.inf, np.float32)
            lum_min = np.minimum.reduceat(lum, groups.start[act])
            threshold[act] = cut_threshold(self.error, lum_min, 0.0)  # error * min_p max(L_p, floor) / s_p
            self.uneven = np.zeros(n_groups, bool)
            lum_mean = np.add.reduceat(lum, groups.start[act]) / (groups.end[act] - groups.start[act])
            self.uneven[act] = lum_min < self.coherence * lum_mean
        self.threshold = threshold
        return threshold

    def _scaled_lum(self):
        """(P,) max(L_p, floor) / s_p (s_p = 0: a black point, L_p = 0)."""
        scale = self.groups.scale
        return floored(self.lum, self.floor) / np.maximum(scale, np.float32(1e-30))

    def frontier(self):
        return self.e_g, self.e_err

    def cut_sizes(self):
        return self.cut_size, self.in_frontier

    def parked_counts(self):
        return self.parked.counts(self.n_groups)

    def pull(self, recheck):
        """Frontier done: blocks whose threshold dropped recheck their parked
        nodes, bounded exactly again (their bounds may be inherited, looser)."""
        with self.timer("cut_selection"):
            e_g, e_node, e_err, e_off = self.parked.remove(lambda g_, n_, err_: err_ > recheck[g_])
            if e_g.size == 0:
                return False
        self._set_frontier(e_g, e_node, self._errors(e_g, e_node), e_off, np.zeros(e_g.size, np.int8))
        return True

    def wanted(self, threshold):
        with self.timer("cut_selection"):
            self.in_frontier = np.bincount(self.e_g, minlength=self.n_groups)
            self.cut_size = self.parked.counts(self.n_groups) + self.in_frontier
        return super().wanted(threshold)

    def split(self, want):
        """Coherence: a block still refining at split_cut nodes splits in 4,
        and so does an uneven one. (A block whose cut is full is done: its
        quadrants would inherit the full cut and could not refine it.)"""
        groups, cut_size = self.groups, self.cut_size
        with self.timer("cut_selection"):
            wanting = np.bincount(self.e_g[want], minlength=self.n_groups) > 0
            split = wanting & (groups.level > 0) & ((cut_size >= self.split_cut)
                                                    | (self.uneven & (cut_size >= self.min_cut_to_judge)))
        if not split.any():
            return False
        self._split(split)
        return True

    def _split(self, split):
        """All entries of the split blocks (frontier and parked) go to their
        quadrants, with their parent's bounds."""
        groups, morton, e_g = self.groups, self.morton, self.e_g
        with self.timer("cut_selection"):
            in_split = split[e_g]
            p_g, p_node, p_err, p_off = self.parked.remove(lambda g_, n_, err_: split[g_])
            s_g = np.r_[e_g[in_split], p_g]
            s_node = np.r_[self.e_node[in_split], p_node]
            s_err = np.r_[self.e_err[in_split], p_err]
            s_off = np.r_[self.e_off[in_split], p_off]
            keep = ~in_split
            self._set_frontier(e_g[keep], self.e_node[keep], self.e_err[keep], self.e_off[keep], self.e_lz[keep])
            parents = np.flatnonzero(split)
            groups.active[parents] = False
            lvl = groups.level[parents] - 1
            child_code = (groups.code[parents][:, None] * 4 + np.arange(4)).reshape(-1)
            child_lvl = np.repeat(lvl, 4)
            c_start = np.empty(child_code.size, np.int64)
            c_end = np.empty(child_code.size, np.int64)
            for level in np.unique(child_lvl):  # a loop over levels (<= 5), not blocks
                m = child_lvl == level
                shifted = morton >> (2 * int(level))
                c_start[m] = np.searchsorted(shifted, child_code[m], side="left")
                c_end[m] = np.searchsorted(shifted, child_code[m], side="right")
            nonempty = c_end > c_start
            parent_of = np.repeat(parents, 4)[nonempty]
            new_ids = groups.add(c_start[nonempty], c_end[nonempty], child_lvl[nonempty], child_code[nonempty])
            rep_c, within_c = _expand(c_start[nonempty], (c_end - c_start)[nonempty])
            self.point_group[c_start[nonempty][rep_c] + within_c] = new_ids[rep_c]
            # Each entry of a parent -> one entry per non-empty quadrant.
            order_p = np.argsort(parent_of, kind="stable")
            par_sorted = parent_of[order_p]
            first = np.searchsorted(par_sorted, s_g, side="left")
            last = np.searchsorted(par_sorted, s_g, side="right")
            rep_e, k = _expand(first, last - first)
            child = new_ids[order_p][first[rep_e] + k]
            n_g = child
            n_node = s_node[rep_e]
            n_off = s_off[rep_e] + (groups.start[child] - groups.start[s_g[rep_e]])
            # A quadrant's points are some of its parent's: the parent's
            # block bound holds for them (inherited). Only entries that
            # the quadrant's own threshold (>= its parent's) cannot settle
            # with it are bounded exactly for the quadrant.
            n_err = s_err[rep_e]
            lum_new = _run_min(self._scaled_lum(), c_start[nonempty], c_end[nonempty])  # (the quadrants' scales)
            exact = np.flatnonzero(n_err > self.error * lum_new[child - new_ids[0]])
        if exact.size:
            n_err[exact] = self._errors(n_g[exact], n_node[exact])
        with self.timer("cut_selection"):
            # (quadrants' inherited bounds: no lazy bounds below them
            # until one is bounded for the quadrant)
            n_lz = np.full(n_g.size, _cuts.LAZY_DEPTH, np.int8)
            n_lz[exact] = 0
            self._set_frontier(np.r_[self.e_g, n_g], np.r_[self.e_node, n_node].astype(np.int32),
                               np.r_[self.e_err, n_err], np.r_[self.e_off, n_off], np.r_[self.e_lz, n_lz])

    def refine(self, want):
        """Park the entries not wanted; replace the wanted by their two
        children, the other child with one shadow ray per point of the
        block."""
        timer, forest, groups, pool = self.timer, self.forest, self.groups, self.pool
        e_g, e_node, e_err, e_off, e_lz = self.e_g, self.e_node, self.e_err, self.e_off, self.e_lz
        with timer("cut_selection"):
            # (index arrays once, then gathers: cheaper than 9 boolean masks)
            keep = np.flatnonzero(~want)
            want = np.flatnonzero(want)
            self.parked.add(e_g, e_node, e_err, e_off, rows=keep)
            r_g, r_node, r_off, r_err = (np.take(e_g, want), np.take(e_node, want), np.take(e_off, want),
                                         np.take(e_err, want))
            r_lz = np.take(e_lz, want)
            if r_g.size == 0:
                self._set_frontier(r_g, r_node, e_err[:0], r_off, r_lz)
                return
            shared = forest.shared[r_node]
            other = forest.other[r_node]
            r_start = groups.start[r_g]
            counts = groups.end[r_g] - r_start
            # per pair (point k of entry e): pt = start_e + k, slot = off_e + k,
            # as repeat(start_e - first_e) + arange with first_e = the entry's
            # first pair
            first = np.cumsum(counts) - counts
            pair = np.arange(int(counts.sum()), dtype=np.int64)
            pt = np.repeat(r_start - first, counts) + pair  # (intp: eval_mg's gathers take it as is)
            parent_mgv = pool.take(np.repeat(r_off - first, counts) + pair)  # (3,E)
        # The other child: one shadow ray per point of the block.
        o_mgv = gather_mgv(forest, self.scene, self.pts, pt, other, self.tracer, self.offset_scale, timer,
                           self.stats_rays, self.n_points, counts=counts)
        with timer("cut_selection"):
            base = pool.append(o_mgv)
            o_off = base + first
        with timer("shading"):
            # n -> s, o: the cut sum changes by (M*G*V_o - M*G*V_n) * I_o
            _add_cut_change(self.radiance, self.indirect, forest, pt, other, o_mgv, parent_mgv, counts,
                            self.light_groups)
        with timer("cut_selection"):
            e_g = np.repeat(r_g, 2)
            e_node = np.stack([shared, other], axis=1).reshape(-1).astype(np.int32)
            e_off = np.stack([r_off, o_off], axis=1).reshape(-1)
            # A child's bound over the block is at most its parent's times
            # the intensity ratio (lightforest._parent_ratio: the parent's
            # bound holds for every light below it); only children that this
            # cannot settle are bounded exactly.
            e_err = np.repeat(r_err, 2) * np.take(forest.parent_ratio, e_node)
            e_err[np.take(forest.leaf, e_node)] = 0
            # Lazy bounds: far above the block's threshold, refined on the
            # inherited bound, up to LAZY_DEPTH levels below an own bound.
            d_next = lazy_depth_next(r_lz.astype(np.int8), r_err, np.take(self.lazy_ok, r_node))
            e_thr = np.take(self.threshold, e_g)
            e_lz = np.repeat(d_next, 2) * (e_err > lazy_thresholds(e_thr))
            # A block whose cut is now full (max_cut) is done: its children
            # are never refined again, so they keep the inherited bound (an
            # upper bound all the same, summed into the error-bound pass).
            full = (self.cut_size + np.bincount(r_g, minlength=self.n_groups)) >= self.max_cut
            over = (e_err > e_thr) & ~np.take(full, e_g)
            exact = np.flatnonzero(over & (e_lz == 0))
            lazy = np.flatnonzero(e_lz)
        if exact.size:
            e_err[exact] = self._errors(np.take(e_g, exact), np.take(e_node, exact))
        if self.visibility is not None and lazy.size:
            with timer("cut_selection"):
                # (the grid still culls lazy entries, as it does exact ones)
                lz_err = e_err[lazy]
                _block_invisibility(lz_err, self.visibility, groups, np.take(e_g, lazy), np.take(e_node, lazy))
                e_err[lazy] = lz_err
        self._set_frontier(e_g, e_node, e_err, e_off, e_lz)

    def finish(self):
        self.pool.release()
        pk_g, _, pk_err, _ = self.parked.arrays()
        self.parked.release()
        groups, point_group, order, n_points = self.groups, self.point_group, self.order, self.n_points
        with self.timer("shading"):
            n_groups = groups.start.size
            cut_g = np.bincount(pk_g, minlength=n_groups)
            err_g = np.bincount(pk_g, weights=pk_err, minlength=n_groups)
            cut_size = cut_g[point_group].astype(np.int32)
            err_sum = err_g[point_group]
            block = (1 << groups.level[point_group]).astype(np.float32)
            # Back to the caller's order.
            inverse = np.empty_like(order)
            inverse[order] = np.arange(n_points)
        indirect, light_groups = self.indirect, self.light_groups
        return CutResult(self.radiance[inverse], cut_size[inverse], self.stats_rays[inverse], err_sum[inverse],
                         CutStats(self.timer.times), None if indirect is None else indirect[inverse], block[inverse],
                         light_groups=None if light_groups is None else light_groups[inverse])
