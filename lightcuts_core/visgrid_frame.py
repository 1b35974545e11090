"""The adaptive visibility grid of one frame: the cells it needs, built only
where they pay for themselves in this frame.

The visibility grid (visgrid.py, seed sec. 3.1) costs S_c * L_k shadow rays
per (cell, node) pair marked invisible, for every surface cell of the
scene, before the first pixel. Built whole, it cost 38 s on Blender's
default cube for a 0.3 s render (the world's 4,096 directions, nothing in
the scene that can block them) and more than it saves on the first render
of every benchmark scene. Here the frame decides:

1. Needed cells: the cells of the frame's shading points (their flat ids in
   the grid that ``VisibilityGrid.build`` lays over the scene). Only those
   can change this frame's image.
2. Cached cells: ``VisibilityGrid`` marks per cell are view-independent,
   so the cells built by earlier renders (other cameras, other frames of
   a static scene) are loaded from one cache file per scene state and only
   the missing cells are considered.
3. The pilot (once per scene state, its figures cached with the cells):
   a few random missing cells (PILOT_FRACTION of the shading points: 1%,
   at least PILOT_MIN_POINTS, PILOT_MIN_CELLS to PILOT_MAX_CELLS cells) are
   probed first: PROBE_RAYS_PER_POINT rays from each of their shading points
   to random lights on its side, against the opaque surfaces the grid's
   rays see; when fewer than PROBE_MIN_BLOCKED are blocked the grid could
   hardly mark anything and the pilot stops there, before shading (its
   blocked_fraction is the probe's); it stops there too when, for the
   probed points on average, less than PROBE_MIN_MARKABLE of the lights
   lie in top nodes (depth <= PROBE_TOP_DEPTH) whose facing probe rays
   from the point's cell are all blocked (markable_light_share; the OBJ
   conference: rays blocked, but whole clusters of at most 10% of the
   lights; its built grids removed no cut node or saved less than their
   build), unless the frame holds at least PILOT_DENSE_POINTS points per
   missing cell (a cell's saving grows with its points: conference.blend
   at 640x480). The probe covers PROBE_CELLS_FACTOR times the pilot's
   cells (the next cells of the same draw), so that its prediction
   depends less on which 8 cells the pilot drew. It stops too, before its
   build, when fewer than PILOT_MIN_INTERIOR_BLOCKS of its cut blocks lie
   whole in its cells (frames whose blocks are as large as the cells: the
   saving, measured on those blocks only, would rest on 0-5 of them).
   The cached figures hold for frames of at most as many shading points
   as the pilot's frame (PilotFigures.frame_points): a larger frame (the
   final render after a low-resolution preview, whose pilot of 54-256
   points can measure no saving where the full frame's measures one) runs
   as a cold render, the preview's entry set aside (the same cells, cuts
   and image as a cold render; its entry replaces the preview's).
   Otherwise the pilot cells are built
   (``cost``) and their points shaded with them, with the render's own
   settings, whole blocks at a time: those cuts are the image's (the
   tiles skip the pilot's whole blocks, PilotShading), so the pilot's own
   shading costs nothing. Where a lookup of the grid answered "invisible"
   the points of the blocks touching the marked cells are shaded again
   without the grid, for the saving; where none did, the cuts with the
   grid are plain Lightcuts' cuts and the saving is 0 with no second
   shading (the OBJ conference: 51% of its rays blocked, marks in 2 of its
   11 pilot cells that its cuts never reach); a pilot grid of no mark at
   all (every cell past its budget, or none marked) is not shaded: the
   tiles shade those points. The grid can only save
   refinements below blocked rays: when fewer than MIN_BLOCKED_FRACTION of
   the (plain) shadow rays are blocked, the saving is 0. Both sides are
   counted work, not timings, so that the same
   scene and view build the same cells on every machine and every run
   (a timed decision gave a farm's machines different cells, cut sizes
   and, in principle, images): ``cost`` is the shadow rays the build
   traces per cell; ``saving`` is the cut nodes the grid removes per
   shading point times NODE_COST_IN_RAYS, what one refined node costs in
   build rays (the refinement's work follows its cut size).
   Budgets (counted rays, VisibilityGrid.build(cell_budget=...)): a
   pilot cell may cost at most PILOT_BUDGET of the frame's plain work
   bound (points x max cut x NODE_COST_IN_RAYS) shared by the pilot's
   cells, and no cell more than its own points' bound (n_c x max cut x
   NODE_COST_IN_RAYS); a cell past its budget is left out (plain Lightcuts
   there), its rays spent. When the pilot's cells hold more than
   PILOT_MIN_CELLS times its target of points, it shades a random sample
   of their blocks (the night city: a few dense cells).
4. The decision per missing cell c holding n_c of the frame's shading
   points: build it when it pays back in this frame,

       n_c * saving > cost,

   so that the grid plus its preprocess is never slower than no grid,
   first render included (up to the pilot and the estimates' noise).
   Cells that do not pay stay unbuilt (nothing is invisible from them:
   plain Lightcuts there); a later render with more shading points in them
   (a closer camera, a larger image) may build them.

The pilot runs before the tiles, alone. With ``RenderSettings(visibility_grid_adaptive=False)`` the
whole grid is built instead (``VisibilityGrid.load_or_build``), for
animations where the scene stays and the camera moves.

Cache file: ``visgrid-frame3-<family>.npz`` in the grid's cache folder,
one per scene family (_family_key: the grid's geometry and build
parameters, the light trees' kinds and sets; never the camera): the built
cells and their marks, each with its key (visgrid_keys.py: the surface in
the cell, the lights and the opaque surfaces its marks depend on), the
cells tried (built or found without surface) with their surface keys,
the pilot's figures, and the scene state it was written for
(``VisibilityGrid.cache_key``: geometry, lights, forest, occluders, build
parameters). The same state: used as stored. An edit (a light moved, a
triangle added): the cells whose key still matches are reused, their
marks moved onto the new light forest's nodes of the same lights; the
others are built again first (they paid before); the pilot's figures are
kept for an edit of at most PILOT_KEEP_CHANGE of the lights and of the
tried cells' surfaces, else a new pilot runs.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time

import numpy as np

from .cancel import check as check_cancel
from . import cache as _cache
from .visgrid import (CACHE_PREFIX, CACHE_TAG, VisibilityGrid, _deepest_tested, _forest_lights, _resolve_params,
                      _tri_cache, _tri_cell_ranges, _triangles_touching, cell_counts, flat_cell_ids, grid_geometry,
                      grid_occluders, merged, points_in_cells)
from .visgrid_keys import CellKeys, cell_surface_keys, light_hashes, surface_keys

FRAME_FORMAT = 3            # 3: one entry per scene family, keys per cell (2: per state; 1: CPU seconds)
PILOT_KEEP_CHANGE = 0.1     # an edit changing at most this share of the lights and of the tried cells' surface keeps the pilot
PILOT_FRACTION = 0.01       # of the frame's shading points, in whole cells
PILOT_MIN_POINTS = 256
PILOT_MIN_CELLS = 8
PILOT_MAX_CELLS = 48
# When its cells hold more than PILOT_MIN_CELLS times its target of points
# (PILOT_FRACTION of the frame's, at least PILOT_MIN_POINTS), the pilot
# shades a random sample of their blocks, whole, of about its target. A
# frame of few dense cells (the night city's 192 x 108 crop of the
# 1920 x 1080 frame: 6 cells of 3,300 points each, all the pilot's) was
# shaded whole by the pilot, in one process before the tiles' workers, and
# with glossy points (whose samples' cuts the tiles do not take from the
# pilot) twice (docs/first_render.md, session 15). The bench scenes' pilots
# (about 1-2.5 times their target) are not sampled.
MIN_BLOCKED_FRACTION = 0.05  # fewer blocked shadow rays: the grid cannot pay
PROBE_RAYS_PER_POINT = 8    # the probe before the pilot: rays per pilot point to random lights
PROBE_CELLS_FACTOR = 4      # the probe's cells: this many times the pilot's (the next ones of its draw)
PROBE_MIN_BLOCKED = 0.005   # fewer of them blocked by opaque surfaces: no pilot shading
# The probe's prediction of a mark (_probe): a (pilot cell, node of depth
# <= PROBE_TOP_DEPTH) pair is "markable" when at least PROBE_MIN_NODE_RAYS
# probe rays from the cell's points face the node's lights and none is
# clear (one clear ray: the build, which marks a pair only when all its
# rays are blocked, can hardly mark it). When the markable nodes hold, for
# the probed points on average, less than PROBE_MIN_MARKABLE of the
# lights (markable_light_share), nothing is built. The probe covers
# PROBE_CELLS_FACTOR times the pilot's cells (the pilot's 8-15 cells alone
# drew shares of 0.11-0.76 in the partition room, 0.003-0.09 in the OBJ
# conference). Pilot draws 0-7 (docs/first_render.md, session 12), share
# of lights over the probe's cells: partition room 0.23-0.49 (64x48 to
# 320x240; the grid pays: x0.5 of plain); at 320x240 the OBJ conference
# 0.02-0.10 (built, its pilot cells saved less than their build: up to
# 7% of the render lost), the 4,000-light room 0.04-0.14 and the
# area-light room 0.04-0.15 (nothing pays beyond the pilot's cells but in
# one draw). Nearer the low side, as a wrong skip loses more (x2) than a
# wrong build (a few %); skipping only loses speed, never correctness.
# A cell's saving grows with its shading points, its build does not: in
# frames of at least PILOT_DENSE_POINTS points per missing cell on
# average, the pilot goes on whatever the share (conference.blend at
# 640x480: 327 points per cell, shares 0.02-0.07, its grid cut the render
# by 8% in session 9; the bench scenes at 320x240: 76-172).
PILOT_DENSE_POINTS = 250
PROBE_TOP_DEPTH = 3
PROBE_MIN_NODE_RAYS = 2
PROBE_MIN_MARKABLE = 0.17
# The saving is measured on the pilot's interior cut blocks only (a
# block's cut changes only where every one of its points lies in a built
# cell). In a frame whose cut blocks are as large as its cells or larger
# (the partition room at 64x48 and 96x72: 7-16 points per cell, blocks of
# 16 points), few of the pilot's blocks are interior: 0-5, where at
# 320x240 28-79 are. A saving counted on fewer blocks than the pilot's own
# smallest sample of cells (PILOT_MIN_CELLS) is no figure to extrapolate
# to every cell (96x72, draws 1 and 7: 2 and 1 blocks, 473 and 926 rays
# per point measured, 199 and 321 cells built, x1.47 and x1.67 of plain;
# at 64x48 every draw built its 27-42 pilot cells for no saving, x1.13-1.73
# of a 0.3 CPU s render): the pilot then stops before its build.
PILOT_MIN_INTERIOR_BLOCKS = PILOT_MIN_CELLS
MAX_BATCHES = 3             # builds per render (the cost is re-counted on each)
# The pilot's build spends at most this share of the frame's plain work
# bound (its points x max cut x NODE_COST_IN_RAYS), shared evenly by its
# cells; a cell past its share is left unbuilt (its rays spent: at most
# about twice its share). It binds where one cell costs as much as a
# frame's refinement: the night city (146,348 lights, 2.46M triangles; a
# 192 x 108 crop of its 1920 x 1080 frame: 6 cells, 976,208 rays per cell,
# a grid that saved 2.4 of 1,483 cut nodes per point; docs/first_render.md,
# session 15). The bench scenes' pilot cells cost 4,800-35,000 rays on
# average, under their shares (38,000-288,000 rays per cell at 320x240 and
# 640x480).
PILOT_BUDGET = 0.005
# What one cut node the grid removes saves, in shadow rays of the grid's
# build (as the decision uses it: saving = nodes removed x this, against
# cost = build rays). Measured offline, not timed at run time: a timed
# decision makes the cells built, hence the image, depend on the machine
# and its load (session 8). Marginal figure, node = ((CPU_plain -
# CPU_grid) / nodes removed) / (CPU_build / build rays), one thread, best
# of 3 alternating runs: partition room 320x240 0.87 (0.22 us per removed
# node / 0.25 us per build ray), 160x120 0.74, OBJ conference 1.59 (11.8
# of 171 nodes removed: the least certain); the median of the three
# (`python -m tools.bench.node_cost --scenes partitions partitions-160x120
# conference interior conference-blend --cells 40 --repeat 3`, load
# average 1-15; docs/first_render.md, session 17). 1.5 before (session 8's
# pilots: 0.06-0.1 s timings).
NODE_COST_IN_RAYS = 0.87


@dataclasses.dataclass
class PilotFigures:
    """What the pilot measured (per scene state, cached): blocked_fraction
    of the plain pilot's shadow rays (the cuts' rays towards their
    representatives; the probe's when the pilot stopped before shading, or
    shaded none plain); probe_blocked, of the probe's rays (towards random
    lights on the point's side: a different figure, 0.4-0.7 where the cuts'
    rays are 0.1-0.8; docs/first_render.md, session 15); cost, the shadow rays traced per
    built cell; saving, the build rays' worth of refinement saved per
    shading point with the grid (cut nodes removed x NODE_COST_IN_RAYS;
    <= 0: none); points and cells of the pilot; seconds the pilot took
    (CPU, reported only: no decision reads it); frame_points, the shading
    points of the frame it was drawn from (a larger frame pilots again)."""

    blocked_fraction: float
    cost: float
    saving: float
    points: int
    cells: int
    seconds: float
    frame_points: int = 0       # the shading points of the frame it sampled (0: unknown, an older entry)
    probe_blocked: float = float("nan")     # the probe's blocked fraction (NaN: an older entry)

    def pays(self, n_points: np.ndarray) -> np.ndarray:
        """(M,) bool for cells holding n_points (M,) shading points:
        n_c * saving > cost."""
        if not (self.saving > 0 and np.isfinite(self.cost)):
            return np.zeros(np.shape(n_points), bool)
        return np.asarray(n_points) * self.saving > self.cost


@dataclasses.dataclass
class FrameGridStats:
    """What the adaptive grid did for one frame: cells_needed (cells holding
    the frame's shading points), cells_cached (of those, found in the
    cache), cells_reused / cells_dropped (an entry of an earlier scene
    state, after an edit: its built cells whose key still matches, kept,
    and the others, built again where they pay; visgrid_keys.py),
    points_reused (the pilot's points whose cuts are the image's,
    PilotShading), cells_abandoned (built past their budget, what they
    could save: left out, their rays spent), cells_built (built by this render, the pilot's included),
    cells_in_grid (in the grid used), from_cache (the pilot's figures came
    from the cache), pilot (PilotFigures or None), seconds (process CPU of
    the whole step), warnings (what went wrong with the cache)."""

    cells_needed: int = 0
    cells_cached: int = 0
    cells_built: int = 0
    cells_in_grid: int = 0
    from_cache: bool = False
    cells_reused: int = 0
    cells_dropped: int = 0
    points_reused: int = 0
    cells_abandoned: int = 0
    pilot: PilotFigures | None = None
    seconds: float = 0.0
    warnings: list = dataclasses.field(default_factory=list)


class _CountingTracer:
    """A Tracer that counts the shadow rays traced and blocked."""

    def __init__(self, tracer):
        self._tracer = tracer
        self.rays = 0
        self.blocked = 0

    def occluded(self, origin, direction, tfar, threads=None):
        blocked = self._tracer.occluded(origin, direction, tfar, threads=threads)
        self.rays += int(blocked.size)
        self.blocked += int(np.count_nonzero(blocked))
        return blocked

    def __getattr__(self, name):
        return getattr(self._tracer, name)


class _CountingGrid:
    """A VisibilityGrid that counts the (point or block, node) lookups it
    answers "invisible" (invisible_hits). None at all: every bound of the
    refinement was the plain one, so its cuts are plain Lightcuts' cuts."""

    def __init__(self, grid):
        self._grid = grid
        self.invisible_hits = 0

    def invisible(self, cell, node):
        out = self._grid.invisible(cell, node)
        self.invisible_hits += int(np.count_nonzero(out))
        return out

    def __getattr__(self, name):
        return getattr(self._grid, name)


@dataclasses.dataclass
class PilotShading:
    """The pilot's shading, reused in the image: index (Q,) int64 sorted,
    rows of the frame's points it shaded (with the pilot cells' grid, the
    grid the tiles use for them); result, their CutResult (Q,).

    The tiles skip these points and take these results (remaining,
    spliced). A cold render then differs from a warm one only there: the
    pilot's blocks are formed among its own points (a tile's among the
    tile's), both plain Lightcuts cuts under the same error criterion, so
    each pixel stays within its cut's error bound against the exact
    reference (tests/core/test_visgrid_frame.py)."""

    index: np.ndarray
    result: object
    cells: np.ndarray | None = None     # (Q,) flat cell id of each point (-1: outside the grid)

    def restricted(self, keep: np.ndarray) -> "PilotShading | None":
        """Only the rows keep (Q,) bool; None when none is kept."""
        from .refiners import merge_results
        rows = np.flatnonzero(keep)
        if rows.size == 0:
            return None
        part = merge_results(rows.size, (np.arange(rows.size), _rows(self.result, rows)))
        return PilotShading(self.index[rows], part, None if self.cells is None else self.cells[rows])

    def for_grid(self, pilot_cells: np.ndarray, grid, blocks) -> "PilotShading | None":
        """The rows whose cuts the final grid gives again: blocks (Q,) of
        the rows; a block is kept when each of its points lies in a pilot
        cell (pilot_cells) or in a cell the final grid does not hold (its
        lookups then answer as the pilot's did)."""
        built = np.zeros(0, np.int64) if grid is None else grid.cell_flat
        bad = ~np.isin(self.cells, pilot_cells) & np.isin(self.cells, built)
        return self.restricted(~np.isin(blocks, blocks[bad]))

    def remaining(self, idx: np.ndarray) -> np.ndarray:
        """The points of idx (T,) (a tile's, sorted) that the pilot did not shade."""
        return idx[~_sorted_isin(idx, self.index)]

    def spliced(self, idx: np.ndarray, res):
        """The CutResult of the points idx (T,) (a tile's, sorted) from res,
        the tile's CutResult of remaining(idx), and the pilot's rows; the
        pilot's phase times are the preprocess's, not the tile's."""
        from .cuts import CutStats
        from .refiners import merge_results
        mine = _sorted_isin(idx, self.index)
        if not mine.any():
            return res
        rows = np.searchsorted(self.index, idx[mine])
        pilot = dataclasses.replace(_rows(self.result, rows), stats=CutStats())
        return merge_results(idx.size, (np.flatnonzero(~mine), res), (np.flatnonzero(mine), pilot))


def _sorted_isin(a: np.ndarray, sorted_b: np.ndarray) -> np.ndarray:
    """(A,) bool: a's elements found in sorted_b (B,)."""
    if sorted_b.size == 0:
        return np.zeros(a.shape, bool)
    k = np.minimum(np.searchsorted(sorted_b, a), sorted_b.size - 1)
    return sorted_b[k] == a


def _rows(res, rows):
    """The CutResult res restricted to rows (R,)."""
    def take(a):
        return None if a is None else np.asarray(a)[rows]
    return dataclasses.replace(res, radiance=take(res.radiance), cut_size=take(res.cut_size),
                               shadow_rays=take(res.shadow_rays), error_bound=take(res.error_bound),
                               indirect=take(res.indirect), block_size=take(res.block_size),
                               light_groups=take(res.light_groups))


def _frame_key(scene, forest) -> str:
    return "frame-" + VisibilityGrid.cache_key(scene, forest)


def _family_key(scene, forest, lo, cell_size, res) -> str:
    """The cache entry's name: what an edit of lights or geometry within
    the scene's bounds leaves alone (the grid's geometry and build
    parameters, the trees' kinds and light sets); the scene state itself
    is checked per cell (visgrid_keys.py)."""
    node_set = getattr(forest, "node_set", None)
    roots = np.asarray(forest.roots, np.int64)
    return _cache.content_key(CACHE_TAG + "-frame-family", dict(
        lo=np.asarray(lo, np.float64), cell_size=np.asarray(cell_size, np.float64), res=np.asarray(res, np.int64),
        tree_kind=forest.kind[roots], tree_set=np.zeros(0) if node_set is None else node_set[roots]),
        dict(_resolve_params({}), frame_format=FRAME_FORMAT))


@dataclasses.dataclass
class _Tested:
    """The current forest's tested nodes (as VisibilityGrid.build tests
    them): tested (N_t,) int32 forest ids in level order, parent (N_t,)
    index of each one's parent among them (-1: root), node_tested (K,)
    (visgrid._deepest_tested), levels: the layout's tested levels."""

    tested: np.ndarray
    parent: np.ndarray
    node_tested: np.ndarray
    tested_index: np.ndarray
    layout: object
    n_levels: int

    @classmethod
    def of(cls, scene, forest):
        layout = _forest_lights(scene, forest)[0]
        n_levels = min(_resolve_params({})["max_depth"] + 1, len(layout.levels))
        tested = np.concatenate(layout.levels[:n_levels]).astype(np.int32)
        tested_index = np.full(forest.rep.shape[0], -1, np.int32)
        tested_index[tested] = np.arange(tested.size, dtype=np.int32)
        par = layout.parent[tested]
        parent = np.where(par >= 0, tested_index[np.maximum(par, 0)], -1)
        return cls(tested, parent, _deepest_tested(forest, layout, tested_index), tested_index, layout, n_levels)

    def propagate(self, marks: np.ndarray) -> np.ndarray:
        """marks (C, N_t) with every tested descendant of a marked node
        marked (VisibilityGrid.build's propagation), in place."""
        for level in self.layout.levels[1:self.n_levels]:
            marks[:, self.tested_index[level]] |= marks[:, self.tested_index[self.layout.parent[level]]]
        return marks


class _SceneKeys:
    """The current scene state's CellKeys and tested nodes, computed on
    first use (a render that neither reuses nor saves needs neither)."""

    def __init__(self, scene, forest, lo, cell_size, res):
        self.scene, self.forest, self.geometry = scene, forest, (lo, cell_size, res)
        self._keys = self._tested = None

    @property
    def tested(self) -> _Tested:
        if self._tested is None:
            self._tested = _Tested.of(self.scene, self.forest)
        return self._tested

    def cell_surface(self, flat: np.ndarray) -> np.ndarray:
        """(C, 2) uint64 surface keys G of the flat cells (C,): the full
        keys' when computed, else from the triangles touching those cells
        only (visgrid_keys.cell_surface_keys: the same values; an entry
        without built cells, the pilot having stopped, costs its cells'
        triangles, not the scene's: the OBJ conference 0.14 -> XXX CPU s of
        frame grid when the probe stops)."""
        if self._keys is not None:
            return self._keys.cell_surface(flat)
        lo, cell_size, res = self.geometry
        tris = self.scene.tri_vertices
        touching = _triangles_touching(tris, lo, cell_size, res, np.asarray(flat, np.int64))
        return cell_surface_keys(tris, grid_occluders(self.scene), _tri_cell_ranges(tris, lo, cell_size, res),
                                 np.asarray(res, np.int64), flat, touching)

    @property
    def light_hash(self) -> np.ndarray:
        """(L, 2) uint64 h of each light (CellKeys.light_hash), without the
        cells' keys when those are not computed."""
        if self._keys is not None:
            return self._keys.light_hash
        layout, target, _ = _forest_lights(self.scene, self.forest)
        return light_hashes(self.scene, self.forest, layout, target)[0]

    @property
    def keys(self) -> CellKeys:
        if self._keys is None:
            lo, cell_size, res = self.geometry
            layout, target, _ = _forest_lights(self.scene, self.forest)
            tris = self.scene.tri_vertices
            occluder = grid_occluders(self.scene)
            ranges = _tri_cell_ranges(tris, lo, cell_size, res)
            # (kept per triangle array, grid and occluders: a light edit that
            # keeps the triangles does not hash them again)
            cached = _tri_cache(tris)
            tag = ("surface keys", tuple(np.asarray(lo, np.float64)), tuple(np.asarray(cell_size, np.float64)),
                   tuple(np.asarray(res, np.int64)), hash(np.packbits(occluder).tobytes()))
            if tag not in cached:
                cached[tag] = surface_keys(tris, occluder, ranges, np.asarray(res, np.int64))
            self._keys = CellKeys.of(self.scene, self.forest, layout, target, lo, cell_size, res, occluder,
                                     ranges, surface=cached[tag])
        return self._keys


def _field(data, name, kind, ndim, shape=None):
    if name not in data:
        raise _cache.DamagedEntry(f"field {name!r} missing")
    a = np.asarray(data[name])
    if a.dtype.kind not in kind or a.ndim != ndim or (shape is not None and a.shape != shape):
        raise _cache.DamagedEntry(f"field {name!r} has dtype {a.dtype} and shape {a.shape}")
    return a


def _load(path, family, state, forest, scene_keys, warnings):
    """(grid or None, tried (M,) int64, PilotFigures or None, cells reused,
    dropped (D,) int64 flat ids of the built cells not reused)
    from the cache entry at path (named by the scene's family key). The
    entry of this very scene state (its state key): as stored. Of an
    earlier state (an edit): the cells whose key still matches (reused),
    the others dropped (the caller builds them again where they pay);
    the pilot's figures and the cells tried without a build are kept only
    for a small edit (PILOT_KEEP_CHANGE). A damaged entry or one that does
    not fit the scene (cache.load_entry, the fields' checks) is reported in
    warnings and ignored (rebuilt, replaced)."""
    empty = None, np.zeros(0, np.int64), None, 0, np.zeros(0, np.int64)
    try:
        data = _cache.load_entry(path)
        if data is None:
            return empty
        if str(data.get("key", "")) != family:
            raise _cache.DamagedEntry("its key does not match its name")
        if "frame_format" not in data or int(data["frame_format"]) != FRAME_FORMAT:
            raise _cache.DamagedEntry(f"frame format, expected {FRAME_FORMAT}")
        tried = _field(data, "cells_tried", "iu", 1).astype(np.int64)
        try:
            figures = json.loads(str(data["pilot"]))
            pilot = PilotFigures(**figures) if figures else None
        except (ValueError, TypeError) as exc:
            raise _cache.DamagedEntry(f"unreadable pilot figures: {exc}") from None
        n_cells = int(_field(data, "n_cells", "iu", 0))
        if str(data.get("state", "")) == state:
            grid = VisibilityGrid._from_arrays(data, forest, family) if n_cells > 0 else None
            return grid, tried, pilot, 0, np.zeros(0, np.int64)
        return _reuse(data, tried, pilot, n_cells, family, scene_keys)
    except (_cache.DamagedEntry, KeyError) as exc:
        warnings.append(f"Visibility grid: the cache entry {path} is damaged ({exc}); "
                        "it was rebuilt and replaced")
        return empty


def _reuse(data, tried, pilot, n_cells, family, scene_keys):
    """_load's answer for an entry of an earlier scene state (visgrid_keys.py)."""
    keys, now = scene_keys.keys, scene_keys.tested
    tried_surface = _field(data, "tried_surface", "u", 2, (tried.size, 2))
    old_lights = _field(data, "light_hashes", "u", 1)
    # (a small edit: the pilot's figures and the cells tried without a build still hold)
    light_change = float(np.mean(~np.isin(keys.light_hash[:, 0], old_lights))) if keys.light_hash.size else 0.0
    kept_tried = np.all(tried_surface == keys.cell_surface(tried), axis=1) if tried.size else np.zeros(0, bool)
    surface_change = 1.0 - float(kept_tried.mean()) if tried.size else 0.0
    small = light_change <= PILOT_KEEP_CHANGE and surface_change <= PILOT_KEEP_CHANGE
    grid, reused, dropped = None, np.zeros(0, np.int64), np.zeros(0, np.int64)
    if n_cells:
        cell_flat = _field(data, "cell_flat", "iu", 1, (n_cells,)).astype(np.int64)
        n_tested = int(_field(data, "n_tested", "iu", 0))
        packed = _field(data, "marks_packed", "u", 2, (n_cells, (n_tested + 7) // 8))
        old_hash = _field(data, "tested_hash", "u", 2, (n_tested, 2))
        stored_key = _field(data, "cell_key", "u", 2, (n_cells, 2))
        if cell_flat.size and (cell_flat.min() < 0 or cell_flat.max() >= int(np.prod(keys.res))):
            raise _cache.DamagedEntry("cell ids out of range")
        marks = np.unpackbits(packed, axis=1, count=n_tested).astype(bool)
        top = marks.copy()
        old_parent = _field(data, "tested_parent", "i", 1, (n_tested,)).astype(np.int64)
        if old_parent.size and old_parent.max() >= n_tested:
            raise _cache.DamagedEntry("tested_parent out of range")
        has_parent = old_parent >= 0
        top[:, has_parent] &= ~marks[:, old_parent[has_parent]]
        # Old tested nodes -> the current forest's tested node with the same lights (or -1).
        new_hash = keys.node_hash[now.tested]
        order = np.lexsort((new_hash[:, 1], new_hash[:, 0]))
        k = np.minimum(np.searchsorted(new_hash[order, 0], old_hash[:, 0]), max(order.size - 1, 0))
        match = order[k] if order.size else np.zeros(n_tested, np.int64)
        found = (new_hash[match] == old_hash).all(axis=1) if order.size else np.zeros(n_tested, bool)
        column = np.where(found, match, -1)                              # (N_t_old,) -> new column
        row, col = np.nonzero(top)
        lost = np.zeros(n_cells, bool)
        lost[row[column[col] < 0]] = True                                # a top mark whose lights changed
        fresh = keys.cell_surface(cell_flat).copy()
        ok = ~lost[row]
        terms = keys.shaft_terms(cell_flat[row[ok]], now.tested[column[col[ok]]])
        np.add.at(fresh, row[ok], terms)
        keep = ~lost & np.all(fresh == stored_key, axis=1)
        new_marks = np.zeros((int(keep.sum()), now.tested.size), bool)
        slot = np.cumsum(keep) - 1
        sel = keep[row]
        new_marks[slot[row[sel]], column[col[sel]]] = True
        now.propagate(new_marks)
        reused = cell_flat[keep]
        dropped = cell_flat[~keep]
        if reused.size:
            grid = VisibilityGrid(lo=np.asarray(data["lo"], np.float64), cell_size=np.asarray(data["cell_size"], np.float64),
                                  resolution=np.asarray(data["resolution"], np.int64), cell_flat=reused,
                                  tested_nodes=now.tested, node_tested=now.node_tested, marks=new_marks,
                                  stats=dict(cells=int(reused.size)), params=_resolve_params({}), key=family)
        # (built cells not reused are tried again: built where they pay)
        tried = tried[~np.isin(tried, cell_flat[~keep])]
        kept_tried = kept_tried[np.isin(np.asarray(data["cells_tried"], np.int64), tried)]
    if not small:
        # (a large edit: a new pilot; the cells tried without a build are tried again)
        return grid, reused, None, int(reused.size), dropped
    tried = np.union1d(tried[kept_tried], reused)
    return grid, tried, pilot, int(reused.size), dropped


def _save(path, family, state, grid, tried, pilot, scene_keys, warnings):
    # (no built cell: the tried cells' surface keys alone, not the scene's)
    keys = scene_keys if grid is None else scene_keys.keys
    arrays = dict(key=np.asarray(family), state=np.asarray(state), frame_format=np.asarray(FRAME_FORMAT),
                  cells_tried=np.asarray(tried, np.int64),
                  tried_surface=keys.cell_surface(np.asarray(tried, np.int64)),
                  light_hashes=np.unique(keys.light_hash[:, 0]),
                  pilot=np.asarray(json.dumps(dataclasses.asdict(pilot) if pilot else {})),
                  n_cells=np.asarray(0 if grid is None else grid.n_cells))
    if grid is not None:
        now = scene_keys.tested
        grid.key = family
        arrays.update(grid._to_arrays())
        arrays.update(key=np.asarray(family), tested_hash=keys.node_hash[grid.tested_nodes],
                      tested_parent=now.parent.astype(np.int64),
                      cell_key=keys.keys(grid.cell_flat, grid.marks, grid.tested_nodes, now.parent))
    folder = os.path.dirname(os.path.abspath(path))
    try:
        _cache.save_npz(path, **arrays)
        _cache.evict(folder, prefix=CACHE_PREFIX, keep=path)
    except (OSError, ValueError) as exc:            # a read-only cache is not fatal
        reason = getattr(exc, "strerror", None) or str(exc)
        warnings.append(f"Visibility grid: cannot save the preprocess in the cache folder {folder} "
                        f"({reason}); it is recomputed at every render (set LIGHTCUTS_CACHE_DIR "
                        "to a writable folder)")


def frame_grid(scene, forest, tracer, points, shade, cache_dir=None, cancel=None, seed=0, blocks=None):
    """(grid or None, FrameGridStats): frame_grid_shaded without the
    pilot's shading."""
    grid, stats, _ = frame_grid_shaded(scene, forest, tracer, points, shade, cache_dir, cancel, seed, blocks)
    return grid, stats


def frame_grid_shaded(scene, forest, tracer, points, shade, cache_dir=None, cancel=None, seed=0, blocks=None,
                      interior_blocks=None, max_cut=None):
    """The visibility grid for this frame's shading points, or None.

    scene, forest: the direct lights the grid is built on; points:
    ShadingPoints of the frame; shade(index (Q,) int64, grid or None,
    tracer) shades those points with the render's settings (the pilot's
    renders, with a grid the pilot's CutResult for the image); blocks
    (P,) int64 or None: the unit of each point that is shaded whole (with
    block cuts the window of four blocks that blockcuts._normal_groups may
    regroup: a point's cut depends on its window's points; None: every
    point its own cut); interior_blocks (P,) int64 or None (= blocks):
    the blocks whose points share a cut, for the pilot's saving; max_cut:
    the render's max cut or None (the pilot cells' build budget). Returns
    (grid or None, FrameGridStats (its warnings are those of
    VisibilityGrid.load_or_build), PilotShading of points the pilot
    shaded with the grid the tiles get for them, or None)."""
    c_start = time.process_time()
    lo, cell_size, res = grid_geometry(scene)
    state = _frame_key(scene, forest)
    family = _family_key(scene, forest, lo, cell_size, res)
    folder = cache_dir or _cache.default_cache_dir()
    path = os.path.join(folder, f"{CACHE_PREFIX}frame{FRAME_FORMAT}-{family[:40]}.npz")
    warnings = []
    scene_keys = _SceneKeys(scene, forest, lo, cell_size, res)
    grid, tried, pilot, reused, dropped = _load(path, family, state, forest, scene_keys, warnings)
    if pilot is not None and pilot.frame_points < len(points.position):
        # The figures of a pilot of a smaller frame (a preview at a lower
        # resolution: fewer points per cell, a smaller sample) do not hold
        # for this one, and the cells built with them are not this frame's
        # (kept, they changed the pilot's blocks and gave the conference at
        # 640x480 a larger cut than a cold render's): the entry is set
        # aside and this frame is decided as by a cold render, its cells,
        # cuts and image the same; its entry replaces the preview's.
        grid, tried, pilot, reused, dropped = None, np.zeros(0, np.int64), None, 0, np.zeros(0, np.int64)

    # (in batches of points: no per-point array of the whole frame)
    needed, per_cell = cell_counts(points.position, lo, cell_size, res)
    missing = ~np.isin(needed, tried)
    stats = FrameGridStats(cells_needed=int(needed.size), cells_cached=int(needed.size - missing.sum()),
                           from_cache=pilot is not None, cells_reused=reused, cells_dropped=int(dropped.size))
    changed = bool(reused or dropped.size)    # (an earlier state's entry: saved under this state)
    rebuild = needed[np.isin(needed, dropped)]
    if rebuild.size:
        # (built before the edit for this frame or another: they paid then,
        # they are built again first, the others only where they pay)
        grid = merged(grid, VisibilityGrid.build(scene, forest, tracer, cancel=cancel, cells=rebuild))
        tried = np.union1d(tried, rebuild)
        stats.cells_built += int(rebuild.size)
    shaded = None
    if missing.any() and pilot is None:
        from .blockcuts import release_spares
        try:
            pilot, pilot_grid, pilot_cells, shaded = _pilot(scene, forest, tracer, points, (lo, cell_size, res),
                                                            needed[missing], per_cell[missing], shade, cancel, seed,
                                                            blocks, interior_blocks, max_cut)
        finally:
            release_spares()   # (the pilot's block-cut buffers, unused after it: in processes the tiles run in the workers)
        if pilot_grid is not None:
            stats.cells_abandoned += int(np.size(pilot_grid.stats.get("abandoned", ())))
        # (a pilot grid of no cell, every one past its budget: none, so that
        # the entry holds the tried cells' keys only, not the scene's)
        grid = merged(grid, pilot_grid) if pilot_grid is not None and pilot_grid.n_cells else grid
        tried = np.union1d(tried, pilot_cells)
        missing &= ~np.isin(needed, pilot_cells)
        stats.cells_built += int(pilot_cells.size) if pilot_grid is not None else 0
        changed = True
    for _ in range(MAX_BATCHES):
        pays = missing & ~np.isin(needed, tried)
        pays[pays] = pilot.pays(per_cell[pays]) if pilot is not None else False
        build = needed[pays]
        if build.size == 0:
            break
        # (each cell at most what it could save were every cut node of its
        # points removed: n_c * max_cut * NODE_COST_IN_RAYS. Not the pilot's
        # mean saving: a cell's cost grows with its marks, and so does its
        # saving -- the partition room at 160x120 left 32 of its 161 cells
        # out at that break-even)
        new = VisibilityGrid.build(scene, forest, tracer, cancel=cancel, cells=build,
                                   cell_budget=None if max_cut is None
                                   else per_cell[pays] * float(max_cut) * NODE_COST_IN_RAYS)
        stats.cells_abandoned += int(np.size(new.stats.get("abandoned", ())))
        if build.size >= pilot.cells:
            # The rays per cell of a bigger sample of cells: a better cost,
            # kept for later renders; cells that pay at the new cost are
            # built in the next batch, so that the next render of this
            # view finds nothing more to build.
            pilot.cost = new.stats["rays"] / build.size
        grid = merged(grid, new)
        tried = np.union1d(tried, build)
        stats.cells_built += int(build.size)
        changed = True
    if shaded is not None:
        # (the pilot's blocks that reach cells built after it have other cuts in the tiles)
        shaded = shaded.for_grid(pilot_cells, grid, shaded.index if blocks is None
                                 else np.asarray(blocks(shaded.index), np.int64))
    if changed:
        _save(path, family, state, grid, tried, pilot, scene_keys, warnings)
    if grid is not None:
        grid.key, grid.path = family, path
        grid.from_cache = not changed
        grid.warnings = warnings
    stats.warnings = warnings
    stats.pilot = dataclasses.replace(pilot) if pilot else None
    stats.cells_in_grid = 0 if grid is None else int(grid.n_cells)
    stats.points_reused = 0 if shaded is None else int(shaded.index.size)
    stats.seconds = time.process_time() - c_start
    return grid, stats, shaded


def _pilot(scene, forest, tracer, points, geometry, cells, per_cell, shade, cancel, seed, blocks=None,
           interior_blocks=None, max_cut=None):
    """Measure what the grid saves and costs on a few random cells of
    ``cells`` (M,) (holding per_cell (M,) shading points; geometry: the grid's
    lo, cell_size, res). Returns
    (PilotFigures, the pilot cells' grid or None, pilot cell ids,
    PilotShading of the pilot's points or None).

    The order (probe, build, shade with the grid, shade plain only where
    a lookup answered "invisible") makes the pilot's shading part of the
    image: its points are shaded once with the grid the tiles would use
    for them, whole blocks at a time (``blocks(rows (R,)) -> (R,) int64``,
    the unit of the frame's points rows shaded whole -- with block cuts
    the window of four blocks -- None: a block per point), in runs of at
    most refiners.POINT_CHUNK points cut between blocks, and
    the tiles skip the blocks whose every point the pilot
    shaded (PilotShading). Where no lookup answers "invisible" the cuts
    with the grid are plain Lightcuts' cuts: no plain shading is needed to
    know the saving is 0."""
    from .refiners import merge_results
    c0 = time.process_time()
    rng = np.random.default_rng([seed, 7211])
    order = rng.permutation(cells.size)
    target = max(PILOT_MIN_POINTS, PILOT_FRACTION * len(points.position))
    n = max(int(np.searchsorted(np.cumsum(per_cell[order]), target) + 1), PILOT_MIN_CELLS)
    n = min(n, PILOT_MAX_CELLS, cells.size)
    pick = np.sort(cells[order[:n]])
    # (the probe's cells: the pilot's and the next ones of the same draw, a
    # larger sample of the frame's cells for the prediction)
    probed = np.sort(cells[order[:min(PROBE_CELLS_FACTOR * n, cells.size)]])
    probe_index = points_in_cells(points.position, *geometry, probed)                      # (Q_p,)
    index = probe_index[np.isin(flat_cell_ids(points.position[probe_index], *geometry), pick)]   # (Q,)
    check_cancel(cancel)      # (the probe's rays are the preprocess's first batch: Esc stops it before them)
    probe, markable = _probe(scene, forest, tracer, points, probe_index, rng, geometry)
    dense = float(np.mean(per_cell)) >= PILOT_DENSE_POINTS        # (points per missing cell)
    if probe < PROBE_MIN_BLOCKED or (markable < PROBE_MIN_MARKABLE and not dense):
        # (nothing opaque between the pilot's points and the lights: no
        # mark is possible, the plain pilot would count 0 blocked rays; or
        # the blocked rays hide whole top nodes of few of the lights, in a
        # frame of few points per cell: the grid built there would save
        # less than its build)
        return (PilotFigures(probe, float("inf"), 0.0, int(index.size), int(pick.size),
                             time.process_time() - c0, len(points.position), probe), None, pick, None)
    # (a frame of few dense cells: the pilot's cells hold far more points
    # than its target; it shades a random sample of their blocks, whole:
    # the saving per point is measured on a sample, the cost per cell on
    # whole cells, the rest of the cells' points are shaded by the tiles)
    if index.size > PILOT_MIN_CELLS * target:
        index = _sampled_blocks(index, blocks, target, np.random.default_rng([seed, 7212]))
    # The pilot's blocks, whole: every point of the frame in a block that
    # holds a pilot cell's point (with block cuts a block's points share a
    # cut; a block reaching other cells is "interior" when it does not).
    shade_index = index if blocks is None else _points_in_blocks(blocks, len(points.position), index)   # (S,)
    block = shade_index if blocks is None else np.asarray(blocks(shade_index), np.int64)           # (S,)
    point_cell = flat_cell_ids(points.position[shade_index], *geometry)                              # (S,)
    keys, inverse = np.unique(block, return_inverse=True)
    # (interior: a block (interior_blocks, of the points sharing a cut) whose
    # points all lie in pilot cells; a window of four blocks is rarely whole)
    cut_block = block if interior_blocks is None else np.asarray(interior_blocks(shade_index), np.int64)   # (S,)
    cut_keys, cut_inverse = np.unique(cut_block, return_inverse=True)
    interior = (np.bincount(cut_inverse, weights=~np.isin(point_cell, pick),
                            minlength=cut_keys.size) == 0)[cut_inverse]
    # (too few interior blocks to measure a saving on: no build, as below
    # PILOT_MIN_INTERIOR_BLOCKS; they are known before the build)
    if int(np.unique(cut_block[interior]).size) < PILOT_MIN_INTERIOR_BLOCKS:
        return (PilotFigures(probe, float("inf"), 0.0, int(index.size), int(pick.size),
                             time.process_time() - c0, len(points.position), probe), None, pick, None)
    # (a pilot cell costs at most what it could save were every cut node of
    # its points removed, n_c * max_cut * NODE_COST_IN_RAYS, and the pilot's
    # cells together PILOT_BUDGET of the frame's plain work at most, P *
    # max_cut * NODE_COST_IN_RAYS: a cell past it is left unbuilt)
    budget = None
    if max_cut is not None:
        bound = float(max_cut) * NODE_COST_IN_RAYS                      # build rays per point, at most
        budget = np.minimum(per_cell[order[:n]] * bound, PILOT_BUDGET * len(points.position) * bound / n)
    grid = VisibilityGrid.build(scene, forest, tracer, cancel=cancel, cells=cells[order[:n]], cell_budget=budget)
    cost = grid.stats["rays"] / max(pick.size, 1)       # shadow rays per built cell
    if not grid.marks.any():
        # (no mark in the pilot's cells -- none built, every one past its
        # budget, or nothing invisible from them: with this grid the cuts
        # are plain Lightcuts' cuts and the saving is 0 with no shading;
        # the tiles shade these points, in parallel, as a warm render does.
        # The night city's crops: 6 cells past their budget, 256 points
        # shaded in the parent process and, being glossy, shaded again by
        # the tiles)
        return (PilotFigures(probe, cost, 0.0, int(index.size), int(pick.size), time.process_time() - c0,
                             len(points.position), probe), grid, pick, None)
    # Shaded with the grid in two calls, by whole blocks: the blocks with
    # a point in a marked cell (a cell holding a mark), and the others
    # (nothing is invisible from them: their cuts are plain Lightcuts').
    marked = np.isin(block, block[np.isin(point_cell, grid.cell_flat[grid.marks.any(axis=1)])])
    looked_up = _CountingGrid(grid)
    runs = [(np.flatnonzero(~marked), grid, _CountingTracer(tracer)),
            (np.flatnonzero(marked), looked_up, _CountingTracer(tracer))]
    parts = {i: _shade_runs(shade, shade_index, rows, block, lookup, counting)
             for i, (rows, lookup, counting) in enumerate(runs) if rows.size}
    with_grid = merge_results(shade_index.size, *[(runs[i][0], res) for i, res in parts.items()])
    removed = 0.0                                       # cut nodes the grid removes, over the interior blocks
    # (the runs whose shadow rays are plain Lightcuts' count for the blocked
    # fraction: the unmarked blocks', the marked blocks' where no lookup
    # answered "invisible", the plain re-shading's; not the marked blocks'
    # shaded with a grid that hid clusters, whose blocked rays it removed)
    plain_runs = [0] + ([1] if not looked_up.invisible_hits else [])
    if looked_up.invisible_hits and (marked & interior).any():
        # (a lookup answered "invisible": the plain cuts of the interior
        # blocks that touch a marked cell tell what that saved; a block is
        # cut alone, the same in any run)
        rows = np.flatnonzero(marked & interior)
        counting = _CountingTracer(tracer)
        plain = _shade_runs(shade, shade_index, rows, block, None, counting)
        removed = float(np.sum(plain.cut_size) - np.sum(with_grid.cut_size[rows]))
        runs[1] = (rows, None, counting)
        plain_runs = [0, 1]
    # (of the plain cuts' shadow rays; none traced: the probe's figure)
    plain_rays = sum(runs[i][2].rays for i in plain_runs)
    blocked = sum(runs[i][2].blocked for i in plain_runs) / plain_rays if plain_rays else probe
    if blocked < MIN_BLOCKED_FRACTION:
        removed = 0.0
    # saving per point = (cut nodes removed per point) x NODE_COST_IN_RAYS,
    # per point of the interior blocks (the others' cells are unknown here)
    saving = removed / max(int(interior.sum()), 1) * NODE_COST_IN_RAYS
    shaded = PilotShading(shade_index, with_grid, point_cell)
    if blocks is not None:
        # (a block longer than a run was cut in pieces: not the tiles' cuts)
        keys_big = keys[np.bincount(inverse, minlength=keys.size) > _point_chunk()]
        if keys_big.size:
            shaded = shaded.restricted(~np.isin(block, keys_big))
    return (PilotFigures(blocked, cost, saving, int(index.size), int(pick.size), time.process_time() - c0,
                         len(points.position), probe),
            grid, pick, shaded)


def _sampled_blocks(index: np.ndarray, blocks, most: float, rng) -> np.ndarray:
    """The points index (Q,) sorted, or when they are more than ``most``
    those of a random sample of their blocks (blocks(rows) -> (R,) int64,
    None: a block per point) holding about ``most`` of them (whole blocks,
    in a random order, until the count reaches it), sorted."""
    if index.size <= most:
        return index
    block = index if blocks is None else np.asarray(blocks(index), np.int64)              # (Q,)
    keys, inverse, count = np.unique(block, return_inverse=True, return_counts=True)       # (B,)
    order = rng.permutation(keys.size)
    n = int(np.searchsorted(np.cumsum(count[order]), most) + 1)                           # blocks to reach it
    keep = np.zeros(keys.size, bool)
    keep[order[:n]] = True
    return index[keep[inverse]]


def _point_chunk() -> int:
    from .refiners import POINT_CHUNK
    return POINT_CHUNK


def _points_in_blocks(blocks, n_points: int, index: np.ndarray) -> np.ndarray:
    """(S,) int64 sorted: every point of the frame (blocks(rows) of its
    n_points points, read in batches of CELL_BATCH_POINTS: no per-point
    array of the frame) in the blocks of the points index (Q,)."""
    from .visgrid import CELL_BATCH_POINTS
    keys = np.unique(np.asarray(blocks(index), np.int64))
    parts = [np.flatnonzero(np.isin(np.asarray(blocks(np.arange(a, min(a + CELL_BATCH_POINTS, n_points))),
                                               np.int64), keys)) + a
             for a in range(0, n_points, CELL_BATCH_POINTS)]                # (a loop per batch of points)
    return np.concatenate(parts).astype(np.int64) if parts else index


def _shade_runs(shade, index, rows, block, grid, tracer):
    """shade(index[rows], grid, tracer), in runs of at most
    refiners.POINT_CHUNK points (the memory of one call: a tile's) cut
    between blocks (block (Q,) of index's points), so that every block is
    shaded whole, as in its tile; the CutResult of rows (R,), in their
    order. (A loop per run.)"""
    from .refiners import POINT_CHUNK, merge_results
    order = np.argsort(block[rows], kind="stable")                     # (R,) rows by block
    sorted_block = block[rows][order]
    bounds = np.r_[np.flatnonzero(np.r_[True, sorted_block[1:] != sorted_block[:-1]]), order.size]  # (B+1,)
    cuts = [0]
    while cuts[-1] < order.size:
        start = cuts[-1]
        end = bounds[np.searchsorted(bounds, start + POINT_CHUNK, side="right") - 1]   # (last block end in reach)
        if end <= start:                                                # (one block longer than a run)
            end = bounds[np.searchsorted(bounds, start, side="right")]
        cuts.append(int(end))
    cuts = list(zip(cuts[:-1], cuts[1:]))
    if len(cuts) == 1:
        return shade(index[rows], grid, tracer)
    parts = []
    for a, b in cuts:
        run = np.sort(order[a:b])                                       # (positions in rows, frame order)
        parts.append((run, shade(index[rows[run]], grid, tracer)))
    return merge_results(rows.size, *parts)


def _probe_blocked(scene, forest, tracer, points, index, rng) -> float:
    """The probe's blocked fraction (_probe), without the cells."""
    return _probe(scene, forest, tracer, points, index, rng)[0]


def _probe(scene, forest, tracer, points, index, rng, geometry=None) -> tuple[float, float]:
    """(blocked, markable) of PROBE_RAYS_PER_POINT probe rays per shading
    point ``index`` (Q,), each towards a uniformly random light of the
    forest on the point's viewer side (dot(geo_normal, w) > 0, w towards
    the light; lights behind the surface give nothing), against the grid's
    occluders (visgrid.occluder_tracer: opaque surfaces): a few thousand
    rays that tell, before anything is built or shaded, whether anything
    can block (the default cube, rooms whose pilot cells see every light:
    0). blocked: the fraction of the facing rays blocked (0 when none
    faces a light). markable: markable_light_share of the points' cells
    (geometry: the grid's lo, cell_size, res; None: 1.0), the mean share
    of the lights in markable nodes (PROBE_TOP_DEPTH, PROBE_MIN_NODE_RAYS:
    a node of depth <= 3 with >= 2 facing rays from the cell's points,
    none clear)."""
    from .shadow import shadow_offset
    from .visgrid import RayEnds, _clear_rays, _forest_lights, occluder_tracer
    layout, target, is_dir = _forest_lights(scene, forest)
    if index.size == 0 or target.shape[0] == 0:
        return 0.0, 0.0
    pt = np.repeat(index, PROBE_RAYS_PER_POINT)                      # (R,)
    light = rng.integers(0, target.shape[0], pt.size)                # (R,) depth-first positions
    x = np.take(points.position, pt, axis=0).astype(np.float32)
    n = np.take(points.geo_normal, pt, axis=0).astype(np.float32)
    y, d = target[light], is_dir[light]
    w = np.where(d[:, None], y, y - x)                                  # towards the light
    front = np.einsum("ij,ij->i", n, w) > 0
    if not front.any():
        return 0.0, 0.0
    # (Soft Falloff spheres' lights: the rays end where the render's and the
    # grid's do, on Cycles' disk: RayEnds, sphere_lights.grid_ray_ends)
    ends = RayEnds.of(scene, forest, layout, tracer)
    clear = _clear_rays(occluder_tracer(scene, tracer), x[front], n[front], y[front], d[front],
                        shadow_offset(scene), 1 << 20, ends=ends,
                        lpos=None if ends is None else light[front])       # (F,)
    blocked = float(1.0 - clear.mean())
    if geometry is None:
        return blocked, 1.0
    cell = flat_cell_ids(x[front], *geometry)                            # (F,) the ray's cell
    point_cell = flat_cell_ids(np.take(points.position, index, axis=0), *geometry)      # (Q,)
    return blocked, markable_light_share(layout, cell, light[front], clear, point_cell)


def markable_light_share(layout, ray_cell: np.ndarray, ray_light: np.ndarray, clear: np.ndarray,
                         point_cell: np.ndarray) -> float:
    """The probe's prediction of what the grid can mark: the mean over the
    pilot's points (their flat cells point_cell (Q,)) of the share of the
    forest's lights that lie in the markable nodes of the point's cell.

    Rays (F,): ray_cell, the cell of each probe ray's origin (-1: outside
    the grid), ray_light its light's depth-first position, clear whether it
    reached the light. A (cell, node of depth <= PROBE_TOP_DEPTH) pair is
    markable when at least PROBE_MIN_NODE_RAYS of the cell's rays go to the
    node's lights and none is clear (the build marks a pair only when all
    its rays are blocked). A cell's share is the union of its markable
    nodes' lights over all lights,

        share(c) = sum over markable k of c with no markable ancestor of count(k) / n_lights,

    the part of every cut below a whole cluster the grid would hide from c
    (the refinement below it is what the grid saves). Weighing by lights,
    not by points holding any markable pair, separates the scenes where the
    grid pays from the others by more (docs/first_render.md, session 12:
    pilot draws 0-7 at 320x240, share of lights: partition room
    0.21-0.76; OBJ conference 0.003-0.092, 4,000-light room 0-0.11,
    area-light room 0-0.19; share of points, the old measure: partitions
    0.39-0.99, conference 0.006-0.51)."""
    n_lights = int(layout.leaf_node.size)
    n_nodes = int(layout.depth.size)
    if n_lights == 0 or point_cell.size == 0:
        return 0.0
    pairs = []                                                            # markable cell * K + node
    for level in layout.levels[:PROBE_TOP_DEPTH + 1]:                     # (a loop per level)
        nodes = level[np.argsort(layout.start[level])]
        start, count = layout.start[nodes], layout.count[nodes]           # (N_d,)
        k = np.maximum(np.searchsorted(start, ray_light, side="right") - 1, 0)   # (F,) the node holding the light
        inside = (ray_light < start[k] + count[k]) & (ray_cell >= 0)      # (a leaf above, outside: none)
        pair, inv = np.unique(ray_cell[inside] * n_nodes + nodes[k[inside]], return_inverse=True)   # (P,)
        facing = np.bincount(inv, minlength=pair.size)                    # (P,) facing rays
        clear_rays = np.bincount(inv, weights=clear[inside], minlength=pair.size)   # (P,) of them clear
        pairs.append(pair[(facing >= PROBE_MIN_NODE_RAYS) & (clear_rays == 0)])
    pairs = np.unique(np.concatenate(pairs))                              # (M,) sorted
    if pairs.size == 0:
        return 0.0
    cell, node = pairs // n_nodes, pairs % n_nodes
    top = np.ones(pairs.size, bool)                                       # (M,) no markable ancestor
    up = node.copy()
    for _ in range(PROBE_TOP_DEPTH):                                      # (a loop per level above)
        up = np.where(up >= 0, layout.parent[np.maximum(up, 0)], -1)
        top &= ~((up >= 0) & np.isin(cell * n_nodes + up, pairs))
    cells, inv = np.unique(cell[top], return_inverse=True)                # (C,)
    share = np.bincount(inv, weights=layout.count[node[top]], minlength=cells.size) / n_lights   # (C,)
    k = np.minimum(np.searchsorted(cells, point_cell), cells.size - 1)   # (Q,)
    return float(np.where(cells[k] == point_cell, share[k], 0.0).mean())
