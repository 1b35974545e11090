"""The grid build's per-triangle arrays (visgrid._tri_cell_ranges, kept per
triangle array; the cell keys' triangle hashes and sums, visgrid_keys)
are computed in runs of triangles with the values of one run over all,
and what is kept is 12 B per triangle, not 48 (docs/PERFORMANCE.md,
"Memory and scale")."""

import tracemalloc

import numpy as np

from lightcuts_core import visgrid, visgrid_keys
from lightcuts_core.memory import traced_peak


def _triangles(n, seed=0):
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-5, 15, (n, 1, 3))
    return np.float32(centre + rng.normal(0, 0.4, (n, 3, 3)))


def _ranges_int64(tris, lo, cs, res):
    """The formula over every triangle at once, in int64 (the code before)."""
    v = tris.astype(np.float64)
    vmin, vmax = v.min(1), v.max(1)
    return (np.clip(np.floor((vmin - lo) / cs).astype(np.int64), 0, res - 1),
            np.clip(np.floor((vmax - lo) / cs).astype(np.int64), 0, res - 1))


def test_ranges_in_runs_are_the_int64_formula(monkeypatch):
    monkeypatch.setattr(visgrid, "RANGE_BATCH_TRIANGLES", 7)
    tris = _triangles(1000)                 # (some beyond the grid: clipped)
    lo, cs, res = np.zeros(3), np.array([0.5, 0.25, 1.0]), np.array([20, 40, 10])
    i0, i1 = visgrid._tri_cell_ranges(tris, lo, cs, res)
    w0, w1 = _ranges_int64(tris, lo, cs, res)
    assert i0.dtype == np.int16 and np.array_equal(i0, w0) and np.array_equal(i1, w1)
    assert (w0 == 0).any() and (w1 == res - 1).any() and (w0 < w1).any()
    big = np.array([40000, 2, 2])           # (an axis beyond int16: int32)
    j0, j1 = visgrid._tri_cell_ranges(tris, lo, np.array([1e-3, 10, 10]), big)
    w0, w1 = _ranges_int64(tris, lo, np.array([1e-3, 10, 10]), big)
    assert j0.dtype == np.int32 and np.array_equal(j0, w0) and np.array_equal(j1, w1)
    cells = np.array([3, 77, 401, 1999])
    touching = visgrid._triangles_touching(tris, lo, cs, res, cells)
    monkeypatch.setattr(visgrid, "RANGE_BATCH_TRIANGLES", 1 << 20)
    assert touching.any() and np.array_equal(touching, visgrid._triangles_touching(tris, lo, cs, res, cells))


def test_keys_in_runs_are_one_run(monkeypatch):
    tris = _triangles(1000, seed=1)
    lo, cs, res = np.zeros(3), np.array([0.5, 0.25, 1.0]), np.array([20, 40, 10])
    occluder = np.arange(1000) % 3 > 0
    ranges = visgrid._tri_cell_ranges(tris, lo, cs, res)
    whole = visgrid_keys.surface_keys(tris, occluder, ranges, res)
    monkeypatch.setattr(visgrid_keys, "RUN_ITEMS", 13)
    assert np.array_equal(visgrid_keys.triangle_hashes(tris, occluder)[::97],
                          np.stack([visgrid_keys.hash_rows(np.c_[tris[i:i + 1].reshape(1, 9).view(np.uint32),
                                                                 np.uint32([occluder[i]])])[0]
                                    for i in range(0, 1000, 97)]))
    runs = visgrid_keys.surface_keys(tris, occluder, ranges, res)
    assert whole.any() and np.array_equal(runs, whole)


def test_ranges_keep_12_bytes_per_triangle(monkeypatch):
    """200,000 triangles: the kept ranges are 2.4 MB, the runs' temporaries
    (4,096 triangles) a fraction of that; the int64 arrays of every
    triangle at once were 9.6 MB kept, ~30 MB at their peak."""
    monkeypatch.setattr(visgrid, "RANGE_BATCH_TRIANGLES", 4096)
    tris = _triangles(200_000, seed=2)
    lo, cs, res = np.zeros(3), np.array([0.5, 0.25, 1.0]), np.array([20, 40, 10])
    tracemalloc.start()
    try:
        with traced_peak() as p:
            i0, i1 = visgrid._tri_cell_ranges(tris, lo, cs, res)
    finally:
        tracemalloc.stop()
    assert i0.nbytes + i1.nbytes == 12 * 200_000
    assert p.bytes < 3.5e6, p.bytes


def test_surface_keys_hold_no_hash_per_triangle(monkeypatch):
    """surface_keys adds each run's triangle hashes to the cells and drops
    them: its peak is a run's temporaries and the cells', not 16 B per
    triangle (the (T, 2) hashes of every triangle at once: 3.2 MB here);
    the keys are those of the hashes of every triangle summed at once."""
    monkeypatch.setattr(visgrid_keys, "RUN_ITEMS", 4096)
    tris = _triangles(200_000, seed=5)
    lo, cs, res = np.zeros(3), np.array([0.5, 0.25, 1.0]), np.array([20, 40, 10])
    occluder = np.arange(200_000) % 5 > 0
    ranges = visgrid._tri_cell_ranges(tris, lo, cs, res)
    tracemalloc.start()
    try:
        with traced_peak() as p:
            keys = visgrid_keys.surface_keys(tris, occluder, ranges, res)
    finally:
        tracemalloc.stop()
    whole = visgrid_keys.cell_sums(visgrid_keys.triangle_hashes(tris, occluder), ranges[0], ranges[1], res)
    assert keys.any() and np.array_equal(keys, whole)
    assert p.bytes < 2.0e6, p.bytes
