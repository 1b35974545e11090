"""The whole-frame pre-passes read the frame's shading points in bounded
batches: their own peak memory does not grow with the image
(docs/PERFORMANCE.md, "Memory and scale"; memory.traced_peak)."""

import tracemalloc
import types

import numpy as np
import pytest

from lightcuts_core import testscenes, visgrid
from lightcuts_core.memory import traced_peak
from lightcuts_core.render import Renderer, _PointPixels, _PointRows
from lightcuts_core.tile_order import TileOrder
from lightcuts_core.visgrid import cell_counts, flat_cell_ids, grid_geometry, points_in_cells
from lightcuts_core.visgrid_frame import frame_grid


def test_cell_counts_and_points_in_cells_are_the_whole_arrays(monkeypatch):
    """Batched (7 positions per batch) = np.unique / np.isin over all of
    them, positions outside the grid included."""
    monkeypatch.setattr(visgrid, "CELL_BATCH_POINTS", 7)
    scene = testscenes.partition_room(50, 8, 6)
    lo, cs, res = grid_geometry(scene)
    rng = np.random.default_rng(3)
    pos = np.float32(rng.uniform(-1, 9, (1000, 3)))   # (some outside the room's grid)
    ids = flat_cell_ids(pos, lo, cs, res)
    cells, counts = cell_counts(pos, lo, cs, res)
    want_cells, want_counts = np.unique(ids[ids >= 0], return_counts=True)
    assert (ids < 0).any() and np.array_equal(cells, want_cells) and np.array_equal(counts, want_counts)
    pick = want_cells[::3]
    assert np.array_equal(points_in_cells(pos, lo, cs, res, pick), np.flatnonzero(np.isin(ids, pick)))
    assert cell_counts(pos[:0], lo, cs, res)[0].size == 0 and points_in_cells(pos[:0], lo, cs, res, pick).size == 0


def _grid_prepass_peak(renderer, scene, n_far, cache_dir):
    """frame_grid's own peak (bytes) over 300 shading points on the floor
    (a few cells) plus n_far points outside the grid (the frame's points it
    must read but that fall in no cell), and its stats."""
    rng = np.random.default_rng(0)
    near = np.c_[rng.uniform(1.0, 1.3, (300, 2)), np.full(300, 0.01)]
    far = np.tile([1.0e4, 1.0e4, 1.0e4], (n_far, 1))
    points = types.SimpleNamespace(position=np.float32(np.r_[near, far]),
                                   geo_normal=np.tile(np.float32([0, 0, 1]), (300 + n_far, 1)))

    def shade(index, grid, tracer):   # (a cut of one node each, no shadow ray: nothing saved)
        from lightcuts_core.cuts import CutResult
        n = index.size
        return CutResult(np.zeros((n, 3)), np.ones(n, np.int32), np.zeros(n, np.int32), np.zeros(n))

    tracemalloc.start()
    try:
        with traced_peak() as peak:
            grid, stats = frame_grid(scene, renderer.forest, renderer.tracer, points, shade,
                                     cache_dir=str(cache_dir))
    finally:
        tracemalloc.stop()
    return peak.bytes, stats


def test_the_grid_prepass_peak_does_not_grow_with_the_frame(tmp_path, monkeypatch):
    """16x the frame's points (8,492 -> 131,372), the same cells: the
    grid's pre-pass peaks within 25% + 256 KiB of the small frame's (before
    the batches: ~100 B per point in flat_cell_ids, ~13 MB against ~1 MB)."""
    monkeypatch.setattr(visgrid, "CELL_BATCH_POINTS", 2048)
    scene = testscenes.partition_room(300, 16, 12)
    renderer = Renderer(scene, threads=1)
    try:
        small, s_stats = _grid_prepass_peak(renderer, scene, 8192, tmp_path / "small")
        large, l_stats = _grid_prepass_peak(renderer, scene, 16 * 8192, tmp_path / "large")
    finally:
        renderer.close()
    assert s_stats.cells_needed == l_stats.cells_needed > 0
    assert l_stats.pilot is not None and l_stats.pilot.points == s_stats.pilot.points == 300
    assert large <= 1.25 * small + (256 << 10), (small, large)


def _pilot_shade(renderer, scene, tmp_path):
    """Renderer.frame_visibility's shade(index, grid, tracer) for the pilot
    over the frame's points (frame_grid not run), and the frame's points."""
    from lightcuts_core import visgrid_frame
    from lightcuts_core.render import RenderSettings
    captured = {}

    def capture(setup, points, xy, settings, cancel=None):
        captured.update(args=(setup, points, xy, settings))
        raise KeyboardInterrupt   # (only the frame's points are wanted)

    original = renderer.frame_visibility
    renderer.frame_visibility = capture
    with pytest.raises(KeyboardInterrupt):
        renderer.render(RenderSettings(threads=1, processes=False, visibility_cache_dir=str(tmp_path)))
    del renderer.frame_visibility
    grid_of = visgrid_frame.frame_grid_shaded
    try:
        visgrid_frame.frame_grid_shaded = lambda *a, **k: captured.update(shade=a[4]) or (None, None, None)
        original(*captured["args"])
    finally:
        visgrid_frame.frame_grid_shaded = grid_of
    return captured["shade"], captured["args"][1]


def test_the_pilot_shades_in_runs_of_a_tile(tmp_path, monkeypatch):
    """The pilot's points (1% of the frame's: 20,000 at 1920 x 1080) are
    shaded in runs of at most refiners.POINT_CHUNK points (here 64): 16 runs
    peak as one run does (within 25% + 256 KiB; in one call: ~4x, measured
    on the conference at 640x480, 16,384 points: 56.8 MiB in one call,
    18.0 MiB in runs of 4,096); every point gets its run's cut."""
    from lightcuts_core import render as render_module
    scene = testscenes.partition_room(300, 48, 36)
    renderer = Renderer(scene, threads=1)
    try:
        shade, points = _pilot_shade(renderer, scene, tmp_path)
        monkeypatch.setattr(render_module, "POINT_CHUNK", 64)
        index = np.arange(16 * 64) + 200
        shade(index, None, renderer.tracer)   # (the refiner's per-thread buffers made once)
        tracemalloc.start()
        try:
            with traced_peak() as one:
                shade(index[:64], None, renderer.tracer)
            with traced_peak() as runs:
                res = shade(index, None, renderer.tracer)
        finally:
            tracemalloc.stop()
        assert res.cut_size.shape == (index.size,)
        assert np.array_equal(res.cut_size[64:128], shade(index[64:128], None, renderer.tracer).cut_size)
        assert runs.bytes <= 1.25 * one.bytes + (256 << 10), (one.bytes, runs.bytes)
    finally:
        renderer.close()


def test_pixels_and_rows_of_the_frame_as_the_arrays_they_replace():
    """_PointPixels[index] = the (P,2) pixel array the render built before
    ((-1, -1) off the camera hits), of rows too; _PointRows = points.take(rows)."""
    scene = testscenes.room_with_point_lights(20, 6, 4)
    rng = np.random.default_rng(1)
    xs, ys, spp = rng.integers(0, 6, 24), rng.integers(0, 4, 24), 2
    point_sample = np.sort(rng.integers(0, xs.size * spp, 100))
    primary = rng.random(100) < 0.6
    old = np.stack([np.repeat(xs, spp)[point_sample], np.repeat(ys, spp)[point_sample]], axis=1)
    old[~primary] = -1
    order = TileOrder(6, 4, 8, np.stack([xs, ys], axis=1), np.zeros(1, np.int64), np.array([0, xs.size]))
    pixels = _PointPixels(order, spp, point_sample, primary)
    index = np.array([0, 5, 99, 5, 42])
    assert np.array_equal(pixels[index], old[index]) and np.array_equal(pixels[np.arange(100)], old)
    rows = np.flatnonzero(primary)
    assert np.array_equal(pixels.of_rows(rows)[np.arange(rows.size)], old[rows])
    points = _frame_points(scene)
    rows = np.arange(0, len(points.position), 3)
    sub = _PointRows(points, rows)
    assert np.array_equal(sub.position, points.position[rows]) and np.array_equal(sub.geo_normal,
                                                                               points.geo_normal[rows])
    taken, want = sub.take(np.array([1, 0, 2])), points.take(rows[[1, 0, 2]])
    assert np.array_equal(taken.position, want.position) and np.array_equal(taken.diffuse, want.diffuse)


def _frame_points(scene):
    renderer = Renderer(scene, threads=1)
    try:
        from lightcuts_core.render import RenderSettings
        settings, _ = RenderSettings(threads=1, processes=False).resolve()
        return renderer._camera_paths(scene, settings, None)[2].points
    finally:
        renderer.close()


if __name__ == "__main__":
    pytest.main([__file__, "-q"])


def test_the_pilot_releases_its_block_cut_buffers(tmp_path, monkeypatch):
    """The grid's pilot shades with block cuts in the render's thread, which
    keeps each tile's pool and parked arrays for its next tile
    (blockcuts._take_spare); after the pilot none are kept (its tiles run in
    the workers: on the night city at 960x540 they held ~100 MiB)."""
    import threading
    from lightcuts_core import blockcuts
    from lightcuts_core.visgrid_frame import frame_grid_shaded
    monkeypatch.setattr(blockcuts, "_spare", threading.local())   # (none from earlier tests in this thread)
    scene = testscenes.partition_room(300, 48, 36)
    renderer = Renderer(scene, threads=1)
    try:
        shade, points = _pilot_shade(renderer, scene, tmp_path)
        kept = []

        def shade_and_look(index, grid, tracer):
            out = shade(index, grid, tracer)
            kept.append(blockcuts.spare_bytes())   # (what the thread keeps after a run of the pilot)
            return out
        grid, stats, shaded = frame_grid_shaded(scene, renderer.forest, renderer.tracer, points, shade_and_look,
                                                cache_dir=str(tmp_path / "grid"))
        assert kept and min(kept) > 0, kept   # (the pilot ran, with block cuts, and its runs kept buffers)
        assert blockcuts.spare_bytes() == 0
    finally:
        renderer.close()
