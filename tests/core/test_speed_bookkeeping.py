"""Pieces behind the speed work of issue 2: the block cuts' running cut sums
(blockcuts._CutSums) and their reused M*G*V pool, the BLAS-free luminance,
the Tracer's Embree CPU time and strided ray rows, and the benchmark's
command line (on a tiny room; it measures nothing here, the figures come
from `make bench`)."""

import io

import numpy as np

from lightcuts_core import blockcuts, testscenes
from tools.bench import core as bench
from lightcuts_core.blockcuts import _add_cut_change, _ParkedBlocks, _Pool, refine_block_cuts
from lightcuts_core.camera import generate_rays
from lightcuts_core.raytrace import Tracer
from lightcuts_core.render import Renderer, RenderSettings, shading_points
from lightcuts_core.shading import LUMINANCE, luminance


def test_cut_sum_intensities_are_exact_sums_of_the_leaves():
    """Every internal node's float64 intensity is the sum of its children's,
    exactly (the running sum's update relies on it), and the leaves keep
    their float32 intensities."""
    scene = testscenes.room_with_point_lights(300, 16, 12)
    forest = Renderer(scene, threads=1).forest
    sums = forest.intensity64  # (3, K)
    internal = np.flatnonzero(forest.shared >= 0)
    assert internal.size > 0
    np.testing.assert_array_equal(sums[:, internal],
                                  sums[:, forest.shared[internal]] + sums[:, forest.other[internal]])
    np.testing.assert_array_equal(sums[:, forest.leaf].T, forest.intensity[forest.leaf].astype(np.float64))
    # internal nodes are within float32 rounding of the forest's intensities
    np.testing.assert_allclose(sums[:, internal].T, forest.intensity[internal], rtol=1e-5)


def test_running_cut_sum_has_no_cancellation():
    """The block cuts' running sum (blockcuts._add_cut_change) stays the sum
    over the current cut of M*G*V * I even where the first estimates are far
    above the final value: the root's M*G*V is 1, every refinement's other
    child gets M*G*V <= 1e-3 (a mostly shadowed point), down to the leaves,
    so the final sum is ~200x below the root's estimate. A float32 update
    ((o - p) * I in float32) is off by ~1e-4 here; the float64 one matches
    the direct sum over the final cut to 1e-12."""
    scene = testscenes.room_with_point_lights(300, 16, 12)
    forest = Renderer(scene, threads=1).forest
    rng = np.random.default_rng(5)
    k = forest.rep.shape[0]
    mgv = np.zeros((k, 3), np.float32)  # M*G*V of every node when it enters the cut
    root = int(forest.roots[0])
    mgv[root] = 1.0
    radiance = np.zeros((1, 3))
    _add_cut_change(radiance, None, forest, np.zeros(1, np.intp), np.array([root]), mgv[[root]])
    cut = np.array([root])
    while True:  # a round refines every internal node of the cut (one tree level)
        parents = cut[forest.shared[cut] >= 0]
        if parents.size == 0:
            break
        shared, other = forest.shared[parents], forest.other[parents]
        mgv[shared] = mgv[parents]
        mgv[other] = (rng.random((other.size, 3)) * 1e-3).astype(np.float32)
        old = [mgv[parents, c] for c in range(3)]
        _add_cut_change(radiance, None, forest, np.zeros(other.size, np.intp), other, mgv[other], old)
        cut = np.concatenate([cut[forest.shared[cut] < 0], shared, other])
    assert forest.leaf[cut].all() and cut.size == scene.n_omni
    direct = (mgv[cut].astype(np.float64) * forest.intensity[cut].astype(np.float64)).sum(axis=0)
    first = float(forest.intensity[root].astype(np.float64).max())
    assert first > 100 * direct.max()  # the cancellation this test is about
    np.testing.assert_allclose(radiance[0], direct, rtol=1e-12)


def test_block_radiance_split_into_direct_and_indirect_adds_up():
    """With VPLs, the indirect part is kept by the same running sums: it is
    at most the radiance and positive where VPLs light the point."""
    scene = testscenes.room_with_point_lights(100, 20, 15)
    renderer = Renderer(scene, threads=1)
    res = renderer.render(RenderSettings(error=0.02, threads=1, visibility_grid=False, indirect=True,
                                         vpl_count=200))
    assert res.indirect is not None
    assert (res.indirect >= -1e-9).all() and (res.indirect <= res.radiance + 1e-6).all()
    assert res.indirect.sum() > 0


def test_luminance_without_blas_matches_the_weights():
    rng = np.random.default_rng(3)
    for dtype in (np.float32, np.float64):
        rgb = rng.random((5, 7, 3)).astype(dtype)
        got = luminance(rgb)
        assert got.dtype == dtype and got.shape == (5, 7)
        want = (rgb.astype(np.float64) * LUMINANCE.astype(np.float64)).sum(axis=-1)
        np.testing.assert_allclose(got, want, rtol=2e-7 if dtype == np.float32 else 1e-15)


def test_tracer_counts_its_cpu_seconds():
    scene = testscenes.room_with_point_lights(50, 32, 24)
    renderer = Renderer(scene, threads=1)
    before = renderer.tracer.cpu_seconds
    renderer.render(RenderSettings(error=0.02, threads=1, visibility_grid=False))
    spent = renderer.tracer.cpu_seconds - before
    assert spent > 0


def test_bench_prints_both_ratios_and_checks_the_cpu_one():
    buf = io.StringIO()
    rows = bench.run([200], 32, 24, ref_pixels=64, error=0.02, max_cut=1000, threads=1, repeat=1, out=buf)
    out = buf.getvalue()
    assert "coherent block cuts" in out  # RenderSettings' default
    assert "CPU / Embree CPU" in out and "lightcuts work / embree time" in out
    assert "lightcuts CPU <= 3x Embree CPU" in out
    row = rows[0]
    assert row["embree_cpu"] > 0 and row["cpu"] >= row["embree_cpu"]
    buf = io.StringIO()
    bench.run([200], 32, 24, ref_pixels=64, error=0.02, max_cut=1000, threads=1, block_cuts=False, out=buf)
    assert "plain (a cut per pixel)" in buf.getvalue()


def test_tile_arrays_pass_to_the_next_tile_of_the_thread_only_when_released(monkeypatch):
    import threading
    # (no spares left by tiles that earlier tests shaded in this thread)
    monkeypatch.setattr(blockcuts, "_spare", threading.local())
    first = _Pool(1000)
    first.append(np.ones((10, 3), np.float32))
    buffer = first.data
    busy = _Pool(10)  # while `first` is in use: a buffer of its own
    assert busy.data is not buffer
    first.release()
    assert _Pool(500).data is buffer  # big enough: reused
    assert _Pool(10).data is not buffer  # (taken by the pool above, not released)
    parked = _ParkedBlocks(100)
    cols = parked.cols
    parked.release()
    assert _ParkedBlocks(1000).cols is not cols  # too small: new arrays
    parked = _ParkedBlocks(50)
    assert parked.cols[0] is not cols[0]  # (the spare went to the one above, never released)


def test_block_cuts_never_read_a_reused_slot_or_entry_before_writing_it():
    """Two tiles in a row on one thread: the second reuses the first's pool
    and parked arrays, here filled with garbage in between (NaN, -1, alive or not);
    its result is the first's (the cut sizes exactly), so no slot or entry
    is read before it is written."""
    scene = testscenes.room_with_point_lights(300, 32, 24)
    renderer = Renderer(scene, threads=1)
    forest = renderer.light_setup(RenderSettings(threads=1, visibility_grid=False).validate()).forest
    ys, xs = np.divmod(np.arange(32 * 24), 32)
    origin, direction = generate_rays(scene, xs + 0.5, ys + 0.5)
    hit, points = shading_points(scene, renderer.tri_normal_geo, origin, direction,
                                 renderer.tracer.intersect(origin, direction))
    xy = np.stack([xs[hit], ys[hit]], axis=1)

    def tile():
        return refine_block_cuts(points, xy, forest, scene, renderer.tracer, 0.02, 1000, renderer.offset_scale)

    a = tile()
    pool, parked = blockcuts._spare.pool, blockcuts._spare.parked
    assert pool is not None and parked is not None
    pool[0].fill(np.nan)
    for col in parked[:4]:
        col.fill(-1)
    parked[4][0::2], parked[4][1::2] = True, False
    b = tile()
    assert blockcuts._spare.pool[0] is pool[0] and blockcuts._spare.parked[0] is parked[0]  # reused, handed back
    assert np.isfinite(b.radiance).all()
    np.testing.assert_array_equal(a.cut_size, b.cut_size)
    # (to float32 rounding: one CI run saw 4 of 768 error bounds differ by
    # 1.6e-9 relative between two calls on fresh arrays; stale contents
    # would show as NaN or as whole wrong entries)
    np.testing.assert_allclose(b.radiance, a.radiance, rtol=1e-6, atol=0)
    np.testing.assert_allclose(b.error_bound, a.error_bound, rtol=1e-6, atol=0)


def test_tracer_takes_strided_ray_rows_as_contiguous_ones():
    """Shadow-ray origins are the first 3 columns of (R,4) rows (shadow.py);
    Embree reads them through their strides, with the same answers."""
    scene = testscenes.room_with_point_lights(10, 8, 6)
    tracer = Tracer(scene.tri_vertices, threads=1)
    rng = np.random.default_rng(5)
    lo, hi = scene.tri_vertices.reshape(-1, 3).min(0), scene.tri_vertices.reshape(-1, 3).max(0)
    rows = np.zeros((4000, 4), np.float32)
    rows[:, :3] = lo + rng.random((4000, 3)) * (hi - lo)
    direction = rng.standard_normal((4000, 3)).astype(np.float32)
    tfar = np.full(4000, float(np.linalg.norm(hi - lo)), np.float32)
    strided = tracer.occluded(rows[:, :3], direction, tfar)
    contiguous = tracer.occluded(np.ascontiguousarray(rows[:, :3]), direction, tfar)
    assert 0 < strided.sum() < strided.size  # some blocked, some clear
    np.testing.assert_array_equal(strided, contiguous)


def test_camera_rays_without_blas_match_the_matrix_product():
    """generate_rays rotates by column products (camera._rotate), not a BLAS
    gemm: the same rays as the camera matrix times the local ones."""
    import dataclasses
    from lightcuts_core.camera import look_at
    base = testscenes.room_with_point_lights(10, 40, 30)
    m = look_at((1.0, -3.0, 1.5), (0.2, 0.5, 0.7))
    m[:3, :3] *= 2.5  # a scaled camera object: the scale is dropped
    rng = np.random.default_rng(2)
    px, py = rng.random(500) * 40, rng.random(500) * 30
    rot = m[:3, :3] / 2.5
    for kind in ("PERSP", "ORTHO"):
        scene = dataclasses.replace(base, camera_to_world=m, camera_type=kind, camera_ortho_scale=3.0)
        origin, direction = generate_rays(scene, px, py)
        sx = (px - 20) / 40 + scene.camera_shift[0]
        sy = (15 - py) / 40 + scene.camera_shift[1]
        if kind == "PERSP":
            half = np.tan(0.5 * scene.camera_fov)
            want = np.stack([sx * 2 * half, sy * 2 * half, -np.ones(500)], axis=1) @ rot.T
            want /= np.linalg.norm(want, axis=1, keepdims=True)
            np.testing.assert_allclose(direction, want, atol=1e-6)
            np.testing.assert_allclose(origin, np.broadcast_to(m[:3, 3], (500, 3)), atol=1e-6)
        else:
            want = m[:3, 3] + np.stack([sx * 3.0, sy * 3.0, np.zeros(500)], axis=1) @ rot.T
            np.testing.assert_allclose(origin, want, atol=1e-5)
            np.testing.assert_allclose(direction, np.broadcast_to(-rot[:, 2], (500, 3)), atol=1e-6)


def test_parked_entries_removed_once_and_counted_per_block():
    """_ParkedBlocks marks removed entries dead instead of copying the rest:
    a removed entry is never returned again, the per-block counts follow,
    and the live entries survive growth of the arrays."""
    rng = np.random.default_rng(7)
    parked = _ParkedBlocks(capacity=16)  # grows several times below
    g = rng.integers(0, 5, 200)
    node = np.arange(200, dtype=np.int32)
    err = rng.random(200).astype(np.float32)
    off = np.arange(200, dtype=np.int64) * 3
    rows = np.flatnonzero(err > 0.2)
    parked.add(g[:50], node[:50], err[:50], off[:50])
    parked.add(g, node, err, off, rows=rows[rows >= 50])  # a subset, gathered in place
    live = np.r_[np.arange(50), rows[rows >= 50]]
    np.testing.assert_array_equal(parked.counts(5), np.bincount(g[live], minlength=5))
    got = parked.remove(lambda g_, n_, e_: e_ > 0.7)
    want = live[err[live] > 0.7]
    np.testing.assert_array_equal(np.sort(got[1]), want)
    np.testing.assert_array_equal(got[3], off[got[1]])
    again = parked.remove(lambda g_, n_, e_: e_ > 0.7)  # already removed: nothing
    assert again[0].size == 0
    live = live[err[live] <= 0.7]
    np.testing.assert_array_equal(parked.counts(5), np.bincount(g[live], minlength=5))
    g_, node_, err_, off_ = parked.arrays()
    np.testing.assert_array_equal(np.sort(node_), np.sort(live))
    np.testing.assert_array_equal(err_, err[node_])
    np.testing.assert_array_equal(g_, g[node_])
