"""The adaptive visibility grid of a frame (visgrid_frame.py): cells built
on demand, only where they pay, cached per cell."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import refiners, testscenes, workers
from lightcuts_core.lightcuts import LightForest
from lightcuts_core.raytrace import Tracer
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.visgrid import (VisibilityGrid, cell_samples, false_invisible_rate, flat_cell_ids,
                                    grid_geometry, merged)
from lightcuts_core.visgrid_frame import PilotFigures, _Tested, frame_grid

from test_visgrid import MAX_FALSE_RATE

LUM = np.array([0.2126, 0.7152, 0.0722])


@pytest.fixture(scope="module")
def partition():
    scene = testscenes.partition_room(2000, width=32, height=24)
    forest = LightForest.build(scene)
    tracer = Tracer(scene.tri_vertices)
    full = VisibilityGrid.build(scene, forest, tracer, max_depth=0)   # (only its cell list)
    yield scene, forest, tracer, full.cell_flat
    tracer.close()


def test_cells_build_only_those_cells_with_the_same_quality(partition):
    scene, forest, tracer, surface_cells = partition
    rng = np.random.default_rng(5)
    pick = np.sort(rng.choice(surface_cells, 200, replace=False))
    grid = VisibilityGrid.build(scene, forest, tracer, cells=pick)
    assert np.all(np.isin(grid.cell_flat, pick)) and grid.n_cells >= 0.95 * pick.size
    assert grid.stats["cells_requested"] == pick.size
    # behind the partitions many clusters are invisible (the whole grid: ~60 %)
    assert grid.invisible_fraction > 0.3, grid.stats
    chk = false_invisible_rate(grid, scene, forest, tracer, n_pairs=3000, points=128, lights=16, seed=99)
    assert chk["checked"] >= 2000
    assert chk["rate"] <= MAX_FALSE_RATE, chk
    # cells not built know nothing: nothing is invisible from them
    other = np.setdiff1d(surface_cells, pick)[:50]
    lo, cs, res = grid_geometry(scene)
    ijk = np.stack([other % res[0], (other // res[0]) % res[1], other // (res[0] * res[1])], 1)
    centre = lo + (ijk + 0.5) * cs
    assert np.all(grid.cell_of(centre) == -1)


def test_cell_samples_lie_in_their_cells(partition):
    scene, _, _, surface_cells = partition
    lo, cs, res = grid_geometry(scene)
    pick = np.sort(surface_cells[::37])
    pos, nrm, v_pos, v_nrm, v_cell, poly_cell = cell_samples(scene.tri_vertices, lo, cs, res, pick, 2000.0,
                                                             np.random.default_rng(1))
    assert pos.shape[0] > 10 * pick.size
    assert np.all(np.isin(flat_cell_ids(pos, lo, cs, res), pick))
    assert np.array_equal(flat_cell_ids(v_pos, lo, cs, res), v_cell)
    assert np.allclose(np.linalg.norm(nrm, axis=1), 1) and np.allclose(np.linalg.norm(v_nrm, axis=1), 1)
    assert set(np.unique(poly_cell)) <= set(pick)


def test_merged_grid_answers_as_its_parts(partition):
    scene, forest, tracer, surface_cells = partition
    a_cells, b_cells = surface_cells[0::3], surface_cells[1::3]
    a = VisibilityGrid.build(scene, forest, tracer, cells=a_cells)
    b = VisibilityGrid.build(scene, forest, tracer, cells=b_cells)
    m = merged(a, b)
    assert np.array_equal(m.cell_flat, np.union1d(a.cell_flat, b.cell_flat))
    rng = np.random.default_rng(2)
    lo, hi = scene.bounds()
    pos = lo + rng.random((5000, 3)) * (hi - lo)
    node = rng.integers(0, forest.rep.shape[0], 5000)
    in_a, in_b = a.cell_of(pos) >= 0, b.cell_of(pos) >= 0
    assert in_a.any() and in_b.any()
    expect = np.where(in_a, a.invisible_at(pos, node), b.invisible_at(pos, node))
    assert np.array_equal(m.invisible_at(pos, node), expect)
    assert merged(None, b) is b


def test_pilot_figures_decide_per_cell():
    fig = PilotFigures(blocked_fraction=0.5, cost=0.01, saving=1e-4, points=10, cells=2, seconds=0.0)
    assert list(fig.pays(np.array([50, 100, 101, 1000]))) == [False, False, True, True]
    none = dataclasses.replace(fig, saving=0.0)
    assert not none.pays(np.array([10 ** 9])).any()
    assert not dataclasses.replace(fig, cost=float("inf")).pays(np.array([10 ** 9])).any()


def test_the_build_counts_its_rays_per_cell(partition):
    """VisibilityGrid.cell_rays: the rays traced for each cell, summing to
    the build's; a cell pays S_c * L_k rays (S_c >= min_cell_points points,
    L_k >= lights_per_node lights) for each of its top marks (a marked
    node whose tested parent is not marked); merged grids keep each cell's."""
    scene, forest, tracer, surface_cells = partition
    pick = np.sort(np.random.default_rng(8).choice(surface_cells, 60, replace=False))
    grid = VisibilityGrid.build(scene, forest, tracer, cells=pick)
    assert grid.cell_rays.shape == (grid.n_cells,) and int(grid.cell_rays.sum()) == grid.stats["rays"]
    parent = _Tested.of(scene, forest).parent
    top = grid.marks.copy()
    top[:, parent >= 0] &= ~grid.marks[:, parent[parent >= 0]]
    p = grid.params
    assert top.sum(axis=1).max() > 0
    assert np.all(grid.cell_rays >= top.sum(axis=1) * p["min_cell_points"] * p["lights_per_node"])
    assert np.all(grid.cell_rays >= len(forest.roots))
    a = VisibilityGrid.build(scene, forest, tracer, cells=pick[::2])
    m = merged(a, grid)
    rays = dict(zip(a.cell_flat.tolist(), a.cell_rays.tolist()))
    for c, r in zip(grid.cell_flat.tolist(), grid.cell_rays.tolist()):
        rays.setdefault(c, r)
    assert m.cell_rays.tolist() == [rays[c] for c in m.cell_flat.tolist()]


def test_a_cell_past_its_budget_is_left_out(partition):
    """VisibilityGrid.build(cell_budget=...): an infinite budget builds the
    same grid as none; a budget of 0 rays traces one ray per root of each
    cell (the first round) and keeps no cell; a budget of half each cell's
    rays leaves out the cells past it (stats["abandoned"]), keeps only cells
    within it, and costs fewer rays than the build without budget."""
    scene, forest, tracer, surface_cells = partition
    pick = np.sort(np.random.default_rng(8).choice(surface_cells, 60, replace=False))
    free = VisibilityGrid.build(scene, forest, tracer, cells=pick)
    same = VisibilityGrid.build(scene, forest, tracer, cells=pick, cell_budget=np.full(pick.size, np.inf))
    assert np.array_equal(same.cell_flat, free.cell_flat) and np.array_equal(same.marks, free.marks)
    assert same.stats["rays"] == free.stats["rays"] and same.stats["abandoned"] == []
    none = VisibilityGrid.build(scene, forest, tracer, cells=pick, cell_budget=np.zeros(pick.size))
    assert none.n_cells == 0 and sorted(none.stats["abandoned"]) == free.cell_flat.tolist()
    assert none.stats["rays"] == free.n_cells * len(forest.roots)
    # (budgets in the order of the cells given, here reversed)
    half = dict(zip(free.cell_flat.tolist(), (free.cell_rays / 2).tolist()))
    given = pick[::-1]
    budget = np.array([half.get(c, np.inf) for c in given.tolist()])
    cut = VisibilityGrid.build(scene, forest, tracer, cells=given, cell_budget=budget)
    assert cut.stats["abandoned"] and cut.stats["rays"] < free.stats["rays"]
    assert not np.isin(cut.stats["abandoned"], cut.cell_flat).any()
    assert np.all(cut.cell_rays <= np.array([half[c] for c in cut.cell_flat.tolist()]))
    assert sorted(cut.stats["abandoned"] + cut.cell_flat.tolist()) == free.cell_flat.tolist()


class _Rays:
    """A tracer counting the shadow rays traced and blocked."""

    def __init__(self, tracer):
        self._tracer, self.rays, self.blocked = tracer, 0, 0

    def occluded(self, origin, direction, tfar, threads=None):
        out = self._tracer.occluded(origin, direction, tfar, threads=threads)
        self.rays, self.blocked = self.rays + out.size, self.blocked + int(np.count_nonzero(out))
        return out

    def __getattr__(self, name):
        return getattr(self._tracer, name)


def test_the_pilots_blocked_fraction_counts_plain_shadow_rays(tmp_path, monkeypatch):
    """PilotFigures.blocked_fraction is of plain Lightcuts' shadow rays: the
    pilot's shadings whose cuts are the plain ones (found here by shading
    the same points without the grid), never those with a grid that hid
    blocked clusters (their blocked rays it removed: in the partition room
    the figure fell well below the probe's). The case: no cut block lies
    whole in the pilot's cells (one block for the frame), so the marked
    blocks are not shaded again plain. probe_blocked is the probe's."""
    from lightcuts_core import visgrid_frame
    from lightcuts_core.visgrid_frame import frame_grid_shaded
    monkeypatch.setattr(visgrid_frame, "PILOT_MIN_INTERIOR_BLOCKS", 0)
    scene = testscenes.partition_room(2000, 160, 120)
    renderer, points, shade, _ = _frame(scene, 160, 120)
    xy = np.stack(np.divmod(np.arange(160 * 120), 160)[::-1], 1)      # (the frame's pixels, row-major)
    assert len(points.position) == xy.shape[0]
    calls = []

    def recording(index, grid, tracer):
        counter = _Rays(tracer)
        res = shade(index, grid, counter)
        plain = grid is None or np.array_equal(res.cut_size, shade(index, None, renderer.tracer).cut_size)
        calls.append((counter.rays, counter.blocked, plain))
        return res

    probed = []
    real_probe = visgrid_frame._probe
    monkeypatch.setattr(visgrid_frame, "_probe", lambda *a, **k: probed.append(real_probe(*a, **k)) or probed[-1])
    grid, stats, _ = frame_grid_shaded(scene, renderer.forest, renderer.tracer, points, recording,
                                       cache_dir=str(tmp_path), blocks=lambda rows: (xy[rows, 1] // 8) * 21 + xy[rows, 0] // 8,
                                       interior_blocks=lambda rows: np.zeros(rows.size, np.int64))
    pilot = stats.pilot
    assert grid is not None and grid.marks.any() and any(not plain for _, _, plain in calls)
    rays = sum(r for r, _, plain in calls if plain)
    blocked = sum(b for _, b, plain in calls if plain)
    assert pilot.probe_blocked == probed[0][0]
    assert pilot.blocked_fraction == (blocked / rays if rays else probed[0][0])
    renderer.close()


def _frame(scene, width, height):
    """The frame's shading points and pixels, and a shade(index, grid,
    tracer) for frame_grid, as the Renderer has them."""
    renderer = Renderer(scene, threads=1)
    captured = {}

    def capture(setup, points, xy, settings, cancel=None):
        captured.update(points=points, xy=xy, settings=settings, setup=setup)
        raise KeyboardInterrupt  # (stop the render: only the shading points are wanted)

    renderer.frame_visibility = capture
    with pytest.raises(KeyboardInterrupt):
        renderer.render(RenderSettings(threads=1))
    calls = []

    def shade(index, grid, tracer):
        calls.append((index.size, grid is not None))
        settings = captured["settings"]
        tile_setup = workers.WorkerSetup(scene, renderer.forest, grid, None, renderer.offset_scale,
                                         refiners.create_refiner(refiners.refiner_name(settings), settings))
        task = workers.TileTask(captured["points"].take(index), captured["xy"][index])
        return workers.shade_tile(tile_setup, tracer, task)

    return renderer, captured["points"], shade, calls


@pytest.mark.parametrize("probe", [True, False], ids=["probe", "no probe"])
def test_no_cell_where_no_shadow_ray_is_blocked(tmp_path, monkeypatch, probe):
    """A floor and a wall, no occluder: the probe finds no blocked ray and
    the pilot shades nothing (without the probe: it builds its cells, which
    hold no mark, and shades nothing either: with a grid of no mark the cuts
    are plain Lightcuts' cuts, the tiles shade those points); nothing is
    built; the next render reads that from the cache and runs no pilot."""
    from lightcuts_core import visgrid_frame
    if not probe:
        monkeypatch.setattr(visgrid_frame, "PROBE_MIN_BLOCKED", -1.0)
        monkeypatch.setattr(visgrid_frame, "PROBE_MIN_MARKABLE", -1.0)
    tiny = testscenes.tiny_scene(96, 72)
    rng = np.random.default_rng(0)
    n = 200
    scene = dataclasses.replace(
        tiny, tri_vertices=tiny.tri_vertices[:4], tri_normals=tiny.tri_normals[:4], tri_material=tiny.tri_material[:4],
        omni_position=np.float32(np.c_[rng.uniform(-1.5, 1.5, (n, 2)), rng.uniform(1, 2.5, n)]),
        omni_intensity=np.full((n, 3), 0.05, np.float32), omni_spot_axis=np.tile(np.float32([0, 0, -1]), (n, 1)),
        omni_spot_cos_half=np.full(n, -2.0, np.float32), omni_spot_blend=np.zeros(n, np.float32)).validate()
    renderer, points, shade, calls = _frame(scene, 96, 72)
    grid, stats = frame_grid(scene, renderer.forest, renderer.tracer, points, shade, cache_dir=str(tmp_path))
    assert stats.cells_built == (0 if probe else stats.pilot.cells) and stats.cells_needed > 20
    assert (grid is None) if probe else not grid.marks.any()
    assert stats.pilot.blocked_fraction < 0.01 and stats.pilot.saving == 0
    assert calls == []              # (without the probe: built, no mark, not shaded)
    calls.clear()
    grid, stats = frame_grid(scene, renderer.forest, renderer.tracer, points, shade, cache_dir=str(tmp_path))
    assert stats.cells_built == 0 and stats.from_cache and calls == []
    renderer.close()


def test_cells_that_pay_are_built_and_cached(tmp_path):
    """Partitions hide most lights: the pilot measures a saving, the cells
    that pay are built (the pilot's among them), the cut falls; the next
    render of the view builds nothing and runs no pilot."""
    scene = testscenes.partition_room(2000, 160, 120)
    renderer, points, shade, calls = _frame(scene, 160, 120)
    grid, stats = frame_grid(scene, renderer.forest, renderer.tracer, points, shade, cache_dir=str(tmp_path))
    pilot = stats.pilot
    assert pilot.blocked_fraction > 0.3 and pilot.saving > 0 and np.isfinite(pilot.cost)
    # with the pilot cells (the points of unmarked cells if any, of marked
    # cells: reused in the image), then plain (the marked cells' points)
    assert [g for _, g in calls] in ([True, True, False], [True, False])
    assert calls[-2][0] >= calls[-1][0] and sum(n for n, g in calls if g) == pilot.points
    assert grid is not None and grid.n_cells == stats.cells_built >= pilot.cells
    lo, cs, res = grid_geometry(scene)
    cells = flat_cell_ids(points.position, lo, cs, res)
    needed, n_points = np.unique(cells, return_counts=True)
    assert np.all(np.isin(grid.cell_flat, needed))
    # the cells left out hold fewer points than the built ones, on average
    built = np.isin(needed, grid.cell_flat)
    if not built.all():
        assert n_points[built].mean() > n_points[~built].mean()
    calls.clear()
    again, stats2 = frame_grid(scene, renderer.forest, renderer.tracer, points, shade, cache_dir=str(tmp_path))
    assert calls == [] and stats2.cells_built == 0 and stats2.cells_cached == stats.cells_built
    assert np.array_equal(again.cell_flat, grid.cell_flat) and np.array_equal(again.marks, grid.marks)
    renderer.close()


def test_adaptive_render_against_the_reference_and_warm_cache(tmp_path):
    """The default render (adaptive grid) keeps the error targets against
    the exact reference; a second render with the cache gives the same
    image without building a cell (the first took the cuts of the pilot's
    blocks from the pilot: the same cuts)."""
    scene = testscenes.partition_room(2000, 160, 120)
    renderer = Renderer(scene, threads=1)
    ref = renderer.render(RenderSettings(reference=True, threads=1))
    cold = renderer.render(RenderSettings(error=0.005, threads=1, visibility_cache_dir=str(tmp_path)))
    frame = cold.stats.visibility_frame
    assert frame.cells_built > 0 and cold.stats.visibility_grid
    warm = renderer.render(RenderSettings(error=0.005, threads=1, visibility_cache_dir=str(tmp_path)))
    assert warm.stats.visibility_frame.cells_built == 0 and warm.stats.visibility_from_cache
    np.testing.assert_array_equal(warm.radiance, cold.radiance)
    np.testing.assert_array_equal(warm.cut_size, cold.cut_size)
    plain = renderer.render(RenderSettings(error=0.005, threads=1, visibility_grid=False))
    lum_ref = ref.radiance @ LUM
    lit = lum_ref > 1e-3 * np.median(lum_ref[lum_ref > 0])

    def rel(res):
        return np.abs(res.radiance @ LUM - lum_ref)[lit] / lum_ref[lit]

    # the sampled marks add no error beyond plain Lightcuts' own (the same
    # settings without the grid), and the cut falls where cells were built
    assert rel(cold).mean() <= 1.1 * rel(plain).mean() + 1e-4, (rel(cold).mean(), rel(plain).mean())
    assert np.percentile(rel(cold), 99) <= 1.1 * np.percentile(rel(plain), 99) + 1e-3
    assert (rel(cold) > 0.1).sum() <= (rel(plain) > 0.1).sum()
    assert cold.stats.cut_mean < plain.stats.cut_mean
    renderer.close()


@pytest.mark.parametrize("block_cuts,chunk,sampled", [(True, None, False), (False, None, False), (True, 64, False),
                                                      (True, None, True), (False, None, True)],
                         ids=["block cuts", "a cut per point", "block cuts, runs of 64 points",
                              "block cuts, a sample of the pilot cells' blocks", "a cut per point, sampled"])
def test_the_pilots_points_are_shaded_once(tmp_path, monkeypatch, block_cuts, chunk, sampled):
    """The tiles skip the points whose cuts the pilot made (with block
    cuts: whole blocks of them; the pilot's runs of refiners.POINT_CHUNK
    points are cut between blocks) and the image takes the pilot's: the
    tiles shade that many fewer points, and the image and its cut sizes
    are those of a warm render, which runs no pilot. Sampled: the pilot's
    cells hold more than PILOT_MIN_CELLS times its target of points (here
    a target of 24 points: the 8 cells hold ~340), and it shades a random
    sample of their blocks, about its target."""
    from lightcuts_core import render as render_module
    from lightcuts_core import visgrid_frame
    if chunk:
        monkeypatch.setattr(refiners, "POINT_CHUNK", chunk)
        monkeypatch.setattr(render_module, "POINT_CHUNK", chunk)
    if sampled:
        monkeypatch.setattr(visgrid_frame, "PILOT_MIN_POINTS", 24)
        monkeypatch.setattr(visgrid_frame, "PILOT_FRACTION", 1e-4)
        monkeypatch.setattr(visgrid_frame, "PILOT_MIN_INTERIOR_BLOCKS", 1)
    scene = testscenes.partition_room(2000, 160, 120)
    renderer = Renderer(scene, threads=1)
    settings = RenderSettings(threads=1, processes=False, block_cuts=block_cuts, visibility_cache_dir=str(tmp_path))
    reused, tiled = [], []
    real_frame, real_shade = renderer.frame_visibility, render_module._workers.shade_tile

    def recording(*args, **kwargs):
        out = real_frame(*args, **kwargs)
        reused.append(0 if out[2] is None else out[2].index.size)
        tiled.clear()               # (the pilot's own calls)
        return out

    def counting(setup, tracer, task):
        tiled.append(len(task.points))
        return real_shade(setup, tracer, task)

    renderer.frame_visibility = recording
    monkeypatch.setattr(render_module._workers, "shade_tile", counting)
    cold = renderer.render(settings)
    pilot = cold.stats.visibility_frame.pilot
    assert pilot is not None and reused[0] > 0
    if sampled:
        # (its target, passed by less than one shading unit: a window of four blocks, or a point)
        side = 1 << max(0, int(np.ceil(np.log2(max(settings.block_size, 1)))))
        assert pilot.points < 24 + ((2 * side) ** 2 if block_cuts else 1)
        assert cold.stats.visibility_frame.cells_built >= 8 and pilot.cells >= 8
    if not block_cuts:
        assert reused[0] == pilot.points
    n_points = cold.stats.shading_points
    assert sum(tiled) == n_points - reused[0]
    tiled.clear()
    warm = renderer.render(settings)
    assert reused[1] == 0 and sum(tiled) == n_points
    np.testing.assert_array_equal(warm.radiance, cold.radiance)
    np.testing.assert_array_equal(warm.cut_size, cold.cut_size)
    np.testing.assert_array_equal(warm.shadow_rays, cold.shadow_rays)
    assert warm.stats.cut_mean == cold.stats.cut_mean
    renderer.close()


def test_cancel_during_the_pilot_gives_an_empty_image(tmp_path, monkeypatch):
    from lightcuts_core import visgrid_frame
    # (at 64x48 the pilot would stop before its build, too few interior
    # blocks: the second check, the build's, would be the tiles')
    monkeypatch.setattr(visgrid_frame, "PILOT_MIN_INTERIOR_BLOCKS", 0)
    scene = testscenes.partition_room(500, 64, 48)
    renderer = Renderer(scene, threads=1)
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 1     # (the first check is the render's own start)

    res = renderer.render(RenderSettings(threads=1, visibility_cache_dir=str(tmp_path)), cancel=cancel)
    assert res.cancelled and not res.radiance.any()
    renderer.close()


@pytest.mark.parametrize("damage", ["garbage", "truncated", "altered", "cells_tried_float", "earlier_state_keys"])
def test_damaged_frame_entry_rebuilt_with_a_warning(tmp_path, damage):
    """The frame grid's cache entry goes through cache.load_entry and
    VisibilityGrid._from_arrays' checks: a damaged one is one warning, the
    same cells are built again and the entry replaced."""
    import os
    from lightcuts_core import cache
    scene = testscenes.partition_room(2000, 160, 120)
    renderer, points, shade, calls = _frame(scene, 160, 120)
    args = (scene, renderer.forest, renderer.tracer, points, shade)
    good, stats = frame_grid(*args, cache_dir=str(tmp_path))
    assert good is not None and not stats.warnings
    path = good.path
    if damage == "garbage":
        open(path, "wb").write(b"not a zip")
    elif damage == "truncated":
        open(path, "r+b").truncate(os.path.getsize(path) // 2)
    else:
        with np.load(path) as npz:
            data = {k: npz[k] for k in npz.files}
        if damage == "altered":     # (the stored checksum kept: np.savez, not cache.save_npz)
            data["marks_packed"] = np.full_like(data["marks_packed"], 0xFF)
            np.savez_compressed(path, **data)
        elif damage == "cells_tried_float":
            data.pop(cache.CHECKSUM)
            data["cells_tried"] = data["cells_tried"].astype(np.float32)
            cache.save_npz(path, **data)
        else:       # (an entry of an earlier scene state, read through its keys per cell)
            data.pop(cache.CHECKSUM)
            data["state"] = np.asarray("frame-an-earlier-state")
            data["cell_key"] = data["cell_key"][:1]
            cache.save_npz(path, **data)
    again, stats = frame_grid(*args, cache_dir=str(tmp_path))
    assert len(stats.warnings) == 1 and "damaged" in stats.warnings[0] and path in stats.warnings[0]
    assert again.warnings == stats.warnings
    third, stats = frame_grid(*args, cache_dir=str(tmp_path))
    assert not stats.warnings and third.from_cache and stats.cells_built == 0
    renderer.close()


def test_the_same_frame_builds_the_same_cells_every_run(tmp_path, monkeypatch):
    """The decision is counted work (rays, cut nodes), never a timing: two
    first renders of one scene, each with an empty cache, build the same
    cells and give the same image and cut sizes (with CPU timings the
    partition room's Cut Size pass differed in ~400 of 3,072 pixels from
    run to run). (The pilot's build budget off: 0.5% of this 3,072-point
    frame's bound is ~2,900 rays per pilot cell, and every cell is past it.)"""
    from lightcuts_core import visgrid_frame
    monkeypatch.setattr(visgrid_frame, "PILOT_BUDGET", float("inf"))
    scene = testscenes.partition_room(400, 64, 48)
    results = []
    for run in range(2):
        settings = RenderSettings(threads=2, processes=False, block_cuts=False,
                                  visibility_cache_dir=str(tmp_path / f"cache{run}"))
        results.append(Renderer(scene).render(settings))
    a, b = results
    assert np.array_equal(a.cut_size, b.cut_size)
    assert np.array_equal(a.radiance, b.radiance)
    assert a.stats.visibility_grid and b.stats.visibility_grid
    assert a.stats.visibility_frame.cells_built == b.stats.visibility_frame.cells_built > 0


def test_pilot_cells_without_a_mark_are_not_shaded(tmp_path, monkeypatch):
    """Shadow rays are blocked (partitions) but the pilot's cells mark
    nothing invisible (a build that finds no mark, patched in): the pilot
    does not shade its points (with its cells their cuts would be plain
    Lightcuts' cuts: the tiles shade them, as in a warm render; it used to
    shade them once in the parent process, wasted where their samples have
    glossy points); its saving is 0, its blocked figure the probe's, and no
    other cell is built."""
    from lightcuts_core import visgrid_frame
    scene = testscenes.partition_room(2000, 160, 120)
    renderer, points, shade, calls = _frame(scene, 160, 120)
    build = VisibilityGrid.build.__func__

    def no_marks(cls, *args, **kwargs):
        grid = build(cls, *args, **kwargs)
        grid.marks[:] = False
        return grid

    monkeypatch.setattr(visgrid_frame.VisibilityGrid, "build", classmethod(no_marks))
    grid, stats = frame_grid(scene, renderer.forest, renderer.tracer, points, shade, cache_dir=str(tmp_path))
    assert stats.pilot.blocked_fraction > 0.3 and stats.pilot.saving == 0
    assert stats.pilot.blocked_fraction == stats.pilot.probe_blocked
    assert calls == []
    assert stats.cells_built == stats.pilot.cells and not grid.marks.any()
    renderer.close()


def test_the_probe_sees_what_blocks(partition):
    """The probe's rays (random lights on each point's side, opaque
    surfaces only): most are blocked behind the partitions, none on a
    floor and a wall with nothing between them and the lights, and far
    fewer when the partitions are alpha cards (the grid sees through
    them)."""
    from lightcuts_core.visgrid_frame import _probe_blocked
    scene, forest, tracer, _ = partition
    renderer, points, _, _ = _frame(scene, 96, 72)
    index = np.arange(points.position.shape[0])
    rng = np.random.default_rng(0)
    assert _probe_blocked(scene, forest, tracer, points, index, rng) > 0.3
    tiny = testscenes.tiny_scene(64, 48)
    floor = dataclasses.replace(tiny, tri_vertices=tiny.tri_vertices[:4], tri_normals=tiny.tri_normals[:4],
                                tri_material=tiny.tri_material[:4]).validate()
    r2, p2, _, _ = _frame(floor, 64, 48)
    assert _probe_blocked(floor, r2.forest, r2.tracer, p2, np.arange(p2.position.shape[0]), rng) == 0
    carded = dataclasses.replace(scene, mat_alpha=np.where(np.arange(len(scene.mat_names)) ==
                                                           testscenes._MAT["partition"], 0.5, 1.0).astype(np.float32))
    carded.validate()
    blocked = _probe_blocked(carded, forest, tracer, points, index, rng)
    assert blocked < 0.5 * _probe_blocked(scene, forest, tracer, points, index, rng)
    renderer.close()
    r2.close()


def test_the_probe_predicts_when_no_node_can_be_marked(tmp_path, monkeypatch, partition):
    """Thin strips (2 cm) over a floor block a few rays (more than
    PROBE_MIN_BLOCKED: the blocked-ray test alone would build) but no
    whole node from any cell: the probe finds no markable pair in most of
    the pilot's points and nothing is built; built anyway, the pilot's
    cells hold no mark. Behind the partitions, most points lie in cells
    with a markable pair."""
    from lightcuts_core import visgrid_frame
    from lightcuts_core.testscenes import _orient, _rects, face_normals
    tiny = testscenes.tiny_scene(96, 72)
    rng = np.random.default_rng(0)
    n = 200
    strips = np.concatenate([_orient(_rects(2, 0.6, [[-2, y - 0.01]], [[2, y + 0.01]]), np.array([0, 0, 2.0]),
                                     outward=False) for y in (-1, -0.5, 0, 0.5, 1)])
    tris = np.ascontiguousarray(np.concatenate([tiny.tri_vertices[:4], strips]), np.float32)
    scene = dataclasses.replace(
        tiny, tri_vertices=tris, tri_normals=np.repeat(face_normals(tris)[:, None, :], 3, axis=1),
        tri_material=np.r_[tiny.tri_material[:4], np.zeros(len(strips))].astype(np.int32),
        omni_position=np.float32(np.c_[rng.uniform(-1.5, 1.5, (n, 2)), rng.uniform(1, 2.5, n)]),
        omni_intensity=np.full((n, 3), 0.05, np.float32), omni_spot_axis=np.tile(np.float32([0, 0, -1]), (n, 1)),
        omni_spot_cos_half=np.full(n, -2.0, np.float32), omni_spot_blend=np.zeros(n, np.float32)).validate()
    renderer, points, shade, calls = _frame(scene, 96, 72)
    probes = []
    probe = visgrid_frame._probe

    def recording(*args, **kwargs):
        probes.append(probe(*args, **kwargs))
        return probes[-1]

    monkeypatch.setattr(visgrid_frame, "_probe", recording)
    grid, stats = frame_grid(scene, renderer.forest, renderer.tracer, points, shade, cache_dir=str(tmp_path / "a"))
    (blocked, markable), = probes
    assert blocked > visgrid_frame.PROBE_MIN_BLOCKED and markable < visgrid_frame.PROBE_MIN_MARKABLE
    assert grid is None and stats.cells_built == 0 and calls == [] and stats.pilot.saving == 0
    monkeypatch.setattr(visgrid_frame, "PROBE_MIN_MARKABLE", -1.0)      # (built anyway: no mark)
    grid, stats = frame_grid(scene, renderer.forest, renderer.tracer, points, shade, cache_dir=str(tmp_path / "b"))
    assert stats.cells_built == stats.pilot.cells > 0 and not grid.marks.any()
    renderer.close()
    scene, forest, tracer, _ = partition
    renderer, points, _, _ = _frame(scene, 96, 72)
    index = np.arange(points.position.shape[0])
    blocked, markable = probe(scene, forest, tracer, points, index, rng, grid_geometry(scene))
    assert markable > 2 * visgrid_frame.PROBE_MIN_MARKABLE
    renderer.close()


def test_the_probe_keeps_the_partition_rooms_grid_for_every_pilot_draw(tmp_path, monkeypatch):
    """The probe's share of the lights in markable nodes, over
    PROBE_CELLS_FACTOR times the pilot's cells: above PROBE_MIN_MARKABLE
    behind the partitions for every pilot draw (render seeds 0-7; over the
    pilot's 8 cells alone, draw 4 gave 0.11: the grid that halves the
    render would have been skipped), so the pilot goes on."""
    from lightcuts_core import visgrid_frame
    scene = testscenes.partition_room(2000, 96, 72)
    renderer, points, shade, calls = _frame(scene, 96, 72)
    probe = visgrid_frame._probe
    shares = []

    def recording(*args, **kwargs):
        shares.append(probe(*args, **kwargs)[1])
        return 0.0, 0.0                         # (stop there: only the prediction is wanted)

    monkeypatch.setattr(visgrid_frame, "_probe", recording)
    for seed in range(8):
        frame_grid(scene, renderer.forest, renderer.tracer, points, shade, cache_dir=str(tmp_path / str(seed)),
                   seed=seed)
    renderer.close()
    assert len(shares) == 8 and min(shares) > visgrid_frame.PROBE_MIN_MARKABLE, shares


def test_a_preview_at_a_lower_resolution_leaves_the_final_render_no_worse(tmp_path):
    """A preview at a low resolution, then the final render at a higher
    one with the same cache: the preview's pilot (a smaller frame, fewer
    points per cell) is not taken for the final frame's; the final render
    builds the cells a cold render builds and gives its cuts, shadow rays
    and image (the conference at 640x480 after 160x120 renders: avg cut
    195.6 against 177.9 cold)."""
    def render(width, height, folder):
        scene = testscenes.partition_room(2000, width, height)
        return Renderer(scene, threads=1).render(RenderSettings(threads=1, visibility_cache_dir=str(folder)))

    cold = render(160, 120, tmp_path / "cold")
    preview = render(16, 12, tmp_path / "warm")
    warm = render(160, 120, tmp_path / "warm")
    c, w = cold.stats.visibility_frame, warm.stats.visibility_frame
    assert c.cells_built > 0 and c.pilot.saving > 0
    # (the preview's pilot, on 54 points, measured no saving: taken for the
    # final frame's, it built nothing there)
    assert preview.stats.visibility_frame.pilot.points < c.pilot.points
    for name in ("blocked_fraction", "saving", "points", "cells"):
        assert getattr(w.pilot, name) == getattr(c.pilot, name), name
    # (decided as by a cold render: the same cells -- built by this render,
    # none of the preview's, those past their budget left out as cold --,
    # cuts, rays and image)
    assert w.cells_built == c.cells_built and w.cells_in_grid == c.cells_in_grid, (w, c)
    assert w.cells_in_grid == w.cells_built - w.cells_abandoned, (w, c)
    np.testing.assert_array_equal(warm.cut_size, cold.cut_size)
    assert warm.stats.shadow_rays == cold.stats.shadow_rays
    np.testing.assert_array_equal(warm.radiance, cold.radiance)


def test_the_probe_aims_at_the_soft_falloff_disk_as_the_grid_does():
    """A Soft Falloff sphere sunk into the floor (test_sphere_lights): the
    render's and the grid's rays to its lights end on Cycles' disk through
    the centre facing the ray's origin (sphere_lights.grid_ray_ends); the
    probe's rays are the grid's: traced (recorded at the tracer) with the
    directions and lengths grid_ray_ends gives for the same origins and
    lights, and many of them end in the disk's plane (before: on the
    sphere's points)."""
    from lightcuts_core import visgrid, visgrid_frame
    from lightcuts_core.shading import ShadingPoints
    from lightcuts_core.shadow import point_offset, shadow_offset
    from lightcuts_core.sphere_lights import grid_ray_ends
    from test_sphere_lights import _floor_sphere_scene
    scene = _floor_sphere_scene()
    forest = LightForest.build(scene)
    tracer = Tracer(scene.tri_vertices)
    c, r = scene.sphere_center[0].astype(np.float64), float(scene.sphere_radius[0])
    rng = np.random.default_rng(0)
    pos = np.float32(np.c_[rng.uniform(-0.5, 2.0, 400), rng.uniform(-1.0, 1.5, 400), np.zeros(400)])
    pos = pos[np.linalg.norm(pos - c.astype(np.float32), axis=1) > r + 0.05]
    p = len(pos)
    n = np.tile(np.float32([0, 0, 1]), (p, 1))
    points = ShadingPoints(pos, n, n.copy(), n.copy(), np.full((p, 3), 0.5, np.float32),
                           np.zeros((p, 3), np.float32), np.zeros(p, np.float32))
    rays = []

    class Recording:
        def occluded(self, origin, direction, tfar):
            rays.append((origin.copy(), direction.copy(), tfar.copy()))
            return tracer.occluded(origin, direction, tfar)

    orig = visgrid.occluder_tracer
    visgrid.occluder_tracer = lambda scene, t: Recording()
    try:
        visgrid_frame._probe(scene, forest, tracer, points, np.arange(p), np.random.default_rng(1))
    finally:
        visgrid.occluder_tracer = orig
    (o, w, tfar), = rays
    # the probe's draws again (the same rng): the light of each traced ray
    layout, target, is_dir = visgrid._forest_lights(scene, forest)
    pt = np.repeat(np.arange(p), visgrid_frame.PROBE_RAYS_PER_POINT)
    light = np.random.default_rng(1).integers(0, target.shape[0], pt.size)
    front = np.einsum("ij,ij->i", n[pt], target[light] - pos[pt]) > 0
    light = light[front]
    ends = visgrid.RayEnds.of(scene, forest, layout, tracer)
    y = target[light]
    eps = np.float32(shadow_offset(scene))
    d = is_dir[light]
    want_w = np.where(d[:, None], y, y - o)               # (as visgrid._clear_rays forms them)
    want_t = np.sqrt(np.einsum("ij,ij->i", want_w, want_w))
    want_w = want_w / np.maximum(want_t, np.float32(1e-30))[:, None]
    grid_ray_ends(o, n[pt][front], ends.light[light], scene, want_w, want_t, np.float32(0), tracer)
    e_y = point_offset(y, eps)                            # (the light end's offset, after the disk)
    want_t = np.where(d, np.float32(1e30), want_t - e_y)
    np.testing.assert_allclose(w, want_w, atol=1e-5)
    np.testing.assert_allclose(tfar, want_t, rtol=1e-5, atol=1e-6)
    end = o.astype(np.float64) + w * (tfar.astype(np.float64) + e_y)[:, None]
    axis = o - c
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    on_disk = (np.abs(np.einsum("ij,ij->i", end - c, axis)) < 1e-4) & (np.linalg.norm(end - c, axis=1) < r)
    assert on_disk.sum() > 100, int(on_disk.sum())


def test_few_interior_blocks_build_no_pilot_cells(tmp_path, monkeypatch):
    """The partition room at 64x48 and 96x72 (7-16 shading points per cell,
    cut blocks of 16 points): fewer than PILOT_MIN_INTERIOR_BLOCKS of the
    pilot's cut blocks lie whole in its cells, the only blocks its saving
    is measured on. The pilot builds nothing although the probe sees the
    partitions block (before: 27-42 pilot cells at 64x48 for no saving;
    at 96x72 draws 1 and 7, 216 and 339 cells from a saving counted on 2
    and 1 blocks, x1.47 and x1.67 of plain). With the gate off the same
    draws build (the control)."""
    from lightcuts_core import visgrid_frame

    def cold(scene, folder, seed):
        renderer = Renderer(scene, threads=1)
        try:
            res = renderer.render(RenderSettings(threads=1, visibility_cache_dir=str(folder), seed=seed))
        finally:
            renderer.close()
        return res.stats.visibility_frame

    for (w, h), seed in (((64, 48), 0), ((96, 72), 1), ((96, 72), 7)):
        scene = testscenes.partition_room(2000, w, h)
        frame = cold(scene, tmp_path / f"{w}-{seed}", seed)
        assert frame.pilot.blocked_fraction > 0.3 > visgrid_frame.PROBE_MIN_BLOCKED      # (the probe went on)
        assert frame.cells_built == 0 and frame.cells_in_grid == 0 and frame.points_reused == 0, frame
        assert frame.pilot.saving == 0 and not np.isfinite(frame.pilot.cost)
    monkeypatch.setattr(visgrid_frame, "PILOT_MIN_INTERIOR_BLOCKS", 0)
    # (and the pilot's build budget off: at 96x72, PILOT_BUDGET of the frame's
    # bound is ~2,900 rays per pilot cell, and 17 of the 18 cells are left out)
    monkeypatch.setattr(visgrid_frame, "PILOT_BUDGET", float("inf"))
    frame = cold(scene, tmp_path / "gate-off", 7)
    assert frame.cells_built > frame.pilot.cells > 0, frame
