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
   blocked_fraction is the probe's).
   Otherwise they are shaded
   with the render's own settings without the grid, counting the shadow
   rays and how many were blocked. The grid can only save refinements
   below blocked rays: when fewer than MIN_BLOCKED_FRACTION of them are
   blocked, no cell is built (the default cube: 0 blocked). Otherwise the
   pilot cells are built (``cost``) and shaded again with them (unless
   they hold no mark at all). Both sides are counted work, not timings, so that the same
   scene and view build the same cells on every machine and every run
   (a timed decision gave a farm's machines different cells, cut sizes
   and, in principle, images): ``cost`` is the shadow rays the build
   traces per cell; ``saving`` is the cut nodes the grid removes per
   shading point times NODE_COST_IN_RAYS, what one refined node costs in
   build rays (the refinement's work follows its cut size).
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

Cache file: ``visgrid-frame-<key>.npz`` in the grid's cache folder, key as
``VisibilityGrid.cache_key`` (geometry, lights, forest, build parameters;
never the camera) with its own tag: the built cells and their marks, the
cells tried (built or found without surface) and the pilot's figures.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time

import numpy as np

from . import cache as _cache
from .visgrid import CACHE_PREFIX, VisibilityGrid, cell_counts, grid_geometry, merged, points_in_cells

FRAME_FORMAT = 2            # 2: cost and saving in build rays (1: CPU seconds)
PILOT_FRACTION = 0.01       # of the frame's shading points, in whole cells
PILOT_MIN_POINTS = 256
PILOT_MIN_CELLS = 8
PILOT_MAX_CELLS = 48
MIN_BLOCKED_FRACTION = 0.05  # fewer blocked shadow rays: the grid cannot pay
PROBE_RAYS_PER_POINT = 8    # the probe before the pilot: rays per pilot point to random lights
PROBE_MIN_BLOCKED = 0.005   # fewer of them blocked by opaque surfaces: no pilot shading
MAX_BATCHES = 3             # builds per render (the cost is re-counted on each)
# What one cut node of the plain refinement costs, in shadow rays of the
# grid's build: the pilots of the partition room, the 4,000-light room and
# the conference room (160x120, per-pixel and block cuts, 2 threads) timed
# 1.57-2.73 us per refined node and 1.21-2.78 us per build ray, ratios
# 0.9-2.3 (noisy: the pilots are 0.06-0.1 s each); the middle of the range.
NODE_COST_IN_RAYS = 1.5


@dataclasses.dataclass
class PilotFigures:
    """What the pilot measured (per scene state, cached): blocked_fraction
    of the plain pilot's shadow rays; cost, the shadow rays traced per
    built cell; saving, the build rays' worth of refinement saved per
    shading point with the grid (cut nodes removed x NODE_COST_IN_RAYS;
    <= 0: none); points and cells of the pilot; seconds the pilot took
    (CPU, reported only: no decision reads it)."""

    blocked_fraction: float
    cost: float
    saving: float
    points: int
    cells: int
    seconds: float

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
    cache), cells_built (built by this render, the pilot's included),
    cells_in_grid (in the grid used), from_cache (the pilot's figures came
    from the cache), pilot (PilotFigures or None), seconds (process CPU of
    the whole step), warnings (what went wrong with the cache)."""

    cells_needed: int = 0
    cells_cached: int = 0
    cells_built: int = 0
    cells_in_grid: int = 0
    from_cache: bool = False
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


def _frame_key(scene, forest) -> str:
    return "frame-" + VisibilityGrid.cache_key(scene, forest)


def _load(path, key, forest, warnings):
    """(grid or None, tried (M,) int64, PilotFigures or None) from the cache
    entry at path; a damaged entry or one that does not fit the scene
    (cache.load_entry, VisibilityGrid._from_arrays' checks, the frame
    fields' own) is reported in warnings and ignored (rebuilt, replaced)."""
    empty = None, np.zeros(0, np.int64), None
    try:
        data = _cache.load_entry(path)
        if data is None:
            return empty
        if str(data.get("key", "")) != key:
            raise _cache.DamagedEntry("its key does not match its name")
        if "frame_format" not in data or int(data["frame_format"]) != FRAME_FORMAT:
            raise _cache.DamagedEntry(f"frame format, expected {FRAME_FORMAT}")
        tried = np.asarray(data["cells_tried"])
        if tried.dtype.kind not in "iu" or tried.ndim != 1:
            raise _cache.DamagedEntry("cells_tried is not a list of cell ids")
        try:
            figures = json.loads(str(data["pilot"]))
            pilot = PilotFigures(**figures) if figures else None
        except (ValueError, TypeError) as exc:
            raise _cache.DamagedEntry(f"unreadable pilot figures: {exc}") from None
        grid = VisibilityGrid._from_arrays(data, forest, key) if int(data["n_cells"]) > 0 else None
    except (_cache.DamagedEntry, KeyError) as exc:
        warnings.append(f"Visibility grid: the cache entry {path} is damaged ({exc}); "
                        "it was rebuilt and replaced")
        return empty
    return grid, tried.astype(np.int64), pilot


def _save(path, key, grid, tried, pilot, warnings):
    arrays = dict(key=np.asarray(key), frame_format=np.asarray(FRAME_FORMAT),
                  cells_tried=np.asarray(tried, np.int64),
                  pilot=np.asarray(json.dumps(dataclasses.asdict(pilot) if pilot else {})),
                  n_cells=np.asarray(0 if grid is None else grid.n_cells))
    if grid is not None:
        grid.key = key
        arrays.update(grid._to_arrays())
        arrays["key"] = np.asarray(key)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        _cache.save_npz(path, **arrays)
        _cache.evict(folder, prefix=CACHE_PREFIX, keep=path)
    except (OSError, ValueError) as exc:            # a read-only cache is not fatal
        reason = getattr(exc, "strerror", None) or str(exc)
        warnings.append(f"Visibility grid: cannot save the preprocess in the cache folder {folder} "
                        f"({reason}); it is recomputed at every render (set LIGHTCUTS_CACHE_DIR "
                        "to a writable folder)")


def frame_grid(scene, forest, tracer, points, shade, cache_dir=None, cancel=None, seed=0):
    """The visibility grid for this frame's shading points, or None.

    scene, forest: the direct lights the grid is built on; points:
    ShadingPoints of the frame; shade(index (Q,) int64, grid or None,
    tracer) shades those points with the render's settings (the pilot's
    renders; its result is discarded). Returns (grid or None,
    FrameGridStats; its warnings are those of VisibilityGrid.load_or_build)."""
    c_start = time.process_time()
    lo, cell_size, res = grid_geometry(scene)
    key = _frame_key(scene, forest)
    folder = cache_dir or _cache.default_cache_dir()
    path = os.path.join(folder, f"{CACHE_PREFIX}frame{FRAME_FORMAT}-{key[6:46]}.npz")
    warnings = []
    grid, tried, pilot = _load(path, key, forest, warnings)

    # (in batches of points: no per-point array of the whole frame)
    needed, per_cell = cell_counts(points.position, lo, cell_size, res)
    missing = ~np.isin(needed, tried)
    stats = FrameGridStats(cells_needed=int(needed.size), cells_cached=int(needed.size - missing.sum()),
                           from_cache=pilot is not None)
    changed = False
    if missing.any() and pilot is None:
        pilot, pilot_grid, pilot_cells = _pilot(scene, forest, tracer, points, (lo, cell_size, res), needed[missing],
                                                per_cell[missing], shade, cancel, seed)
        grid = merged(grid, pilot_grid) if pilot_grid is not None else grid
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
        new = VisibilityGrid.build(scene, forest, tracer, cancel=cancel, cells=build)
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
    if changed:
        _save(path, key, grid, tried, pilot, warnings)
    if grid is not None:
        grid.key, grid.path = key, path
        grid.from_cache = not changed
        grid.warnings = warnings
    stats.warnings = warnings
    stats.pilot = dataclasses.replace(pilot) if pilot else None
    stats.cells_in_grid = 0 if grid is None else int(grid.n_cells)
    stats.seconds = time.process_time() - c_start
    return grid, stats


def _pilot(scene, forest, tracer, points, geometry, cells, per_cell, shade, cancel, seed):
    """Measure what the grid saves and costs on a few random cells of
    ``cells`` (M,) (holding per_cell (M,) shading points; geometry: the grid's
    lo, cell_size, res). Returns
    (PilotFigures, the pilot cells' grid or None, pilot cell ids)."""
    c0 = time.process_time()
    rng = np.random.default_rng([seed, 7211])
    order = rng.permutation(cells.size)
    target = max(PILOT_MIN_POINTS, PILOT_FRACTION * len(points.position))
    n = max(int(np.searchsorted(np.cumsum(per_cell[order]), target) + 1), PILOT_MIN_CELLS)
    pick = np.sort(cells[order[:min(n, PILOT_MAX_CELLS, cells.size)]])
    index = points_in_cells(points.position, *geometry, pick)
    probe = _probe_blocked(scene, forest, tracer, points, index, rng)
    if probe < PROBE_MIN_BLOCKED:
        # (nothing opaque between the pilot's points and the lights: no
        # mark is possible, the plain pilot would count 0 blocked rays)
        return (PilotFigures(probe, float("inf"), 0.0, int(index.size), int(pick.size),
                             time.process_time() - c0), None, pick)
    counting = _CountingTracer(tracer)
    plain = shade(index, None, counting)
    blocked = counting.blocked / max(counting.rays, 1)
    if blocked < MIN_BLOCKED_FRACTION:
        return (PilotFigures(blocked, float("inf"), 0.0, int(index.size), int(pick.size),
                             time.process_time() - c0), None, pick)
    grid = VisibilityGrid.build(scene, forest, tracer, cancel=cancel, cells=pick)
    cost = grid.stats["rays"] / max(pick.size, 1)       # shadow rays per built cell
    # (no mark in any pilot cell: nothing can change, no second shading)
    removed = 0.0                                       # cut nodes the grid removes, summed over the points
    if grid.marks.any():
        removed = float(np.sum(plain.cut_size) - np.sum(shade(index, grid, tracer).cut_size))
    # saving per point = (cut nodes removed per point) x NODE_COST_IN_RAYS
    saving = removed / max(index.size, 1) * NODE_COST_IN_RAYS
    return (PilotFigures(blocked, cost, saving, int(index.size), int(pick.size), time.process_time() - c0),
            grid, pick)


def _probe_blocked(scene, forest, tracer, points, index, rng) -> float:
    """Fraction of PROBE_RAYS_PER_POINT probe rays per shading point
    ``index`` (Q,) blocked by the grid's occluders (visgrid.occluder_tracer:
    opaque surfaces), each towards a uniformly random light of the forest
    on the point's viewer side (dot(geo_normal, w) > 0, w towards the
    light; lights behind the surface give nothing): a few thousand rays
    that tell, before the plain pilot shades anything, whether anything
    can block (the default cube, rooms whose pilot cells see every light:
    0). 0 when no probe ray faces a light."""
    from .shadow import shadow_offset
    from .visgrid import _clear_rays, _forest_lights, occluder_tracer
    layout, target, is_dir = _forest_lights(scene, forest)
    if index.size == 0 or target.shape[0] == 0:
        return 0.0
    pt = np.repeat(index, PROBE_RAYS_PER_POINT)                      # (R,)
    light = rng.integers(0, target.shape[0], pt.size)                # (R,) depth-first positions
    x = np.take(points.position, pt, axis=0).astype(np.float32)
    n = np.take(points.geo_normal, pt, axis=0).astype(np.float32)
    y, d = target[light], is_dir[light]
    w = np.where(d[:, None], y, y - x)                                  # towards the light
    front = np.einsum("ij,ij->i", n, w) > 0
    if not front.any():
        return 0.0
    clear = _clear_rays(occluder_tracer(scene, tracer), x[front], n[front], y[front], d[front],
                        float(shadow_offset(scene)), 1 << 20)
    return float(1.0 - clear.mean())
