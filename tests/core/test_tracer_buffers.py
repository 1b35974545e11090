"""raytrace.Tracer hands Embree the scene's vertices in place (shared
buffers, raytrace._shared_mesh) instead of embreex's TriangleMesh copy:
the hits and shadow rays are those of the copy, bit for bit, and Embree's
memory is smaller by the copy (docs/PERFORMANCE.md, "Memory and scale")."""

import mmap

import numpy as np

from lightcuts_core import raytrace


def _triangles(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.float32(rng.uniform(-5, 5, (n, 1, 3)) + rng.normal(0, 0.5, (n, 3, 3)))


def _rays(n, seed=1):
    rng = np.random.default_rng(seed)
    return np.float32(rng.uniform(-6, 6, (n, 3))), np.float32(rng.normal(size=(n, 3)))


def _trace(tris, shared, monkeypatch):
    monkeypatch.setattr(raytrace, "SHARED_VERTICES", shared)
    tracer = raytrace.Tracer(tris, threads=2)
    o, d = _rays(80_000)
    hits = tracer.intersect(o, d)
    blocked = tracer.occluded(o, d, np.full(len(o), 2.5, np.float32))
    return tracer, hits, blocked


def _same(a, b):
    (_, ha, ba), (_, hb, bb) = a, b
    for f in ("tri", "t", "u", "v"):
        assert np.array_equal(getattr(ha, f), getattr(hb, f)), f
    assert np.array_equal(ba, bb)
    assert 0.2 < (ha.tri >= 0).mean() < 0.95 and 0.1 < ba.mean() < 0.9   # (a test that can fail)


def test_shared_buffers_trace_as_the_copy(monkeypatch):
    tris = _triangles(30_000)
    shared = _trace(tris, True, monkeypatch)
    assert isinstance(shared[0]._mesh, tuple)          # (the shared path was taken, not the fallback)
    assert shared[0]._mesh[0].ctypes.data == tris.ctypes.data   # (read in place: no copy)
    _same(shared, _trace(tris, False, monkeypatch))


def test_vertices_ending_on_a_page_are_padded(monkeypatch):
    """Embree reads 4 bytes past the last float3 vertex: an array ending on
    a page boundary is copied with room for them; a read-only view (a worker's
    shared block) is read in place."""
    n = 4096                                          # (36 B per triangle: 36 pages)
    page = mmap.mmap(-1, 36 * n)                      # (page-aligned, nothing mapped after it)
    tris = np.frombuffer(page, np.float32).reshape(n, 3, 3)
    tris[:] = _triangles(n, seed=3)
    assert (tris.ctypes.data + tris.nbytes) % mmap.PAGESIZE == 0
    padded = _trace(tris, True, monkeypatch)
    kept = padded[0]._mesh[0]
    assert kept.ctypes.data != tris.ctypes.data and kept.size == tris.size + 4
    assert np.array_equal(kept[:tris.size], tris.reshape(-1))
    _same(padded, _trace(np.array(tris), False, monkeypatch))
    view = _triangles(5000, seed=4)
    view.flags.writeable = False
    ro = _trace(view, True, monkeypatch)
    assert ro[0]._mesh[0].ctypes.data == view.ctypes.data
    _same(ro, _trace(view, False, monkeypatch))
    del padded, kept, tris


def test_corner_indices_one_array_per_process_and_the_workers_from_the_block(monkeypatch):
    """Embree's (T,3) corner indices 3t + c are one array for every tracer
    of a process (raytrace.corner_indices), and a worker's tracer reads the
    set-up's shared block's (workers.pickle_setup puts them in; the hits
    those of the copy). Fails before: every tracer made its own."""
    from lightcuts_core import shared_arrays, testscenes, workers
    monkeypatch.setattr(raytrace, "SHARED_VERTICES", True)
    tris = _triangles(30_000)
    a, b = raytrace.Tracer(tris, threads=1), raytrace.Tracer(tris.copy(), threads=1)
    assert a._mesh[1] is b._mesh[1] is raytrace.corner_indices(len(tris))
    assert np.array_equal(a._mesh[1], np.arange(3 * len(tris)).reshape(-1, 3))
    assert not a._mesh[1].flags.writeable
    # wrong ones are not used: a tracer of other triangles makes its own
    c = raytrace.Tracer(tris[:100], threads=1, corners=a._mesh[1])
    assert c._mesh[1].shape == (100, 3) and c._mesh[1] is not a._mesh[1]
    # the worker's side, in this process: the set-up through shared memory
    scene = testscenes.room_with_point_lights(50, 16, 12)
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1024)   # (the room's 120 triangles: 1,440 B)
    parent = raytrace.Tracer(scene.tri_vertices, threads=1)
    from lightcuts_core.render import Renderer
    renderer = Renderer(scene, threads=1)
    try:
        message, packed = workers.pickle_setup(workers.WorkerSetup(scene, renderer.forest), shared=True)
        try:
            tracer, setup = workers._load_setup(message[1], raytrace.Tracer)
            corners = tracer._mesh[1]
            assert shared_arrays.shared_bytes(corners) == corners.nbytes == 12 * scene.tri_vertices.shape[0]
            assert np.array_equal(corners, parent._mesh[1])
            o, d = _rays(20_000)
            mine, theirs = parent.intersect(o, d), tracer.intersect(o, d)
            for f in ("tri", "t", "u", "v"):
                assert np.array_equal(getattr(mine, f), getattr(theirs, f)), f
            assert (mine.tri >= 0).any()
            tracer.close()
            del tracer, setup, corners
        finally:
            shared_arrays.release()
            packed.close()
    finally:
        renderer.close()
        parent.close()
