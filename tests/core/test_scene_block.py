"""The Renderer's scene held once in shared memory (scene_block.py): its
Scene, light forest and Embree tracer on read-only views of blocks made
when the Renderer is made, the workers mapping the same blocks; the blocks
gone with close() and after an interrupted render; private arrays with a
warning when no block can be made; the images those of private arrays."""

import gc
import os
import weakref

import numpy as np
import pytest

from lightcuts_core import scene_block, shared_arrays, testscenes, workers
from lightcuts_core.render import Renderer, RenderSettings, render

from test_workers import _assert_same, _settings


@pytest.fixture(scope="module")
def scene():
    return testscenes.room_with_point_lights(400, 48, 36)


@pytest.fixture
def small_blocks(monkeypatch):
    """Every array of at least 1 KiB shared (the test scenes are small)."""
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1024)


def _our_files():
    """This process's blocks in /dev/shm (shared_arrays names them lc<pid>_...)."""
    if not os.path.isdir("/dev/shm"):
        return []
    return sorted(n for n in os.listdir("/dev/shm") if n.startswith(f"lc{os.getpid():x}_"))


def _arrays(obj):
    return {k: v for k, v in vars(obj).items() if isinstance(v, np.ndarray) and v.nbytes >= 1024}


def test_the_renderer_holds_read_only_views_of_its_blocks(scene, small_blocks):
    r = Renderer(scene, threads=2)
    try:
        names = r._blocks.names()
        assert len(names) == 2 and set(names) <= set(shared_arrays.owned_blocks())
        if os.path.isdir("/dev/shm"):
            assert set(names) <= set(_our_files())
        for part in (r.scene, r.forest):
            arrays = _arrays(part)
            assert arrays
            for name, a in arrays.items():
                assert not a.flags.writeable, name
                assert shared_arrays.shared_bytes(a) == a.nbytes, name
        # the values are the scene's and the forest's
        np.testing.assert_array_equal(r.scene.tri_vertices, scene.tri_vertices)
        np.testing.assert_array_equal(r.scene.mat_diffuse, scene.mat_diffuse)
        assert shared_arrays.shared_bytes(scene.tri_vertices) == 0   # (the caller's stay its own)
        # Embree reads the block's vertices and corner indices in place
        vertices, corners = r.tracer._mesh
        assert vertices.ctypes.data == r.scene.tri_vertices.ctypes.data
        assert corners is r.tri_corners and shared_arrays.shared_bytes(corners) == corners.nbytes
        with pytest.raises(ValueError):
            r.scene.tri_vertices[0, 0, 0] = 1.0
        with pytest.raises(ValueError):
            r.forest.bbox_min[0] = 0.0
    finally:
        r.close()


def test_a_render_set_up_references_the_blocks_instead_of_copying(scene, small_blocks):
    """The set-up sent to the workers pickles the held arrays as references
    (no second copy); the workers view them in shared memory."""
    r = Renderer(scene, threads=2)
    try:
        setup = workers.WorkerSetup(r.scene, r.forest, None, None, r.offset_scale, tri_corners=r.tri_corners)
        message, packed = workers.pickle_setup(setup)
        try:
            held = len(_arrays(r.scene)) + len(_arrays(r.forest)) + 1
            assert packed.n_referenced >= held
            assert packed.nbytes < 1024 * 64   # (only what is not held: the forest's small caches)
        finally:
            if packed is not None:
                packed.close()
        parent = workers.setup_array_bytes(setup)   # (shared, private) in the parent
        assert parent[0] > 10 * parent[1]
        for pid, shared, private, _ in workers.shared_pool(2).probe(setup):
            assert (shared, private) == parent, pid
    finally:
        r.close()


def test_close_releases_the_blocks(scene, small_blocks):
    r = Renderer(scene, threads=2)
    names = r._blocks.names()
    assert names
    r.render(_settings("block_cuts", threads=2, processes=True))
    vertices = r.scene.tri_vertices
    r.close()
    # (views held after close stay readable: their pages go with the last
    # of them; unmapped under them, this read would crash the process)
    assert vertices.sum() == scene.tri_vertices.sum()
    mapping = weakref.ref(vertices.base)
    assert not set(names) & set(shared_arrays.owned_blocks())
    assert not set(names) & set(_our_files())
    r.close()   # (twice: nothing happens)
    del r, vertices
    gc.collect()
    assert mapping() is None   # (the block's mapping freed with its last view)
    # a Renderer collected without close() releases them too
    r = Renderer(scene, threads=2)
    names = r._blocks.names()
    del r
    gc.collect()
    assert not set(names) & set(_our_files()) and not set(names) & set(shared_arrays.owned_blocks())


def test_an_interrupted_render_leaves_no_block_behind(scene, small_blocks):
    """Ctrl-C (KeyboardInterrupt) during a render in worker processes:
    render() leaves no file in /dev/shm; a Renderer keeps only its own
    blocks, until close()."""
    def interrupt(fraction, tile):
        raise KeyboardInterrupt

    before = _our_files()
    with pytest.raises(KeyboardInterrupt):
        render(scene, _settings("block_cuts", threads=2, processes=True), progress=interrupt)
    gc.collect()
    assert _our_files() == before
    r = Renderer(scene, threads=2)
    with pytest.raises(KeyboardInterrupt):
        r.render(_settings("block_cuts", threads=2, processes=True), progress=interrupt)
    if os.path.isdir("/dev/shm"):
        assert _our_files() == sorted(before + r._blocks.names())   # (the render's own block gone)
    r.close()
    gc.collect()
    assert _our_files() == before


def test_no_room_for_the_blocks_keeps_private_arrays_with_a_warning(scene, small_blocks, monkeypatch):
    """/dev/shm too small (posix_fallocate: ENOSPC): the scene's arrays stay
    private and writable as before, every render says so, the image is the
    one of held arrays."""
    if not hasattr(os, "posix_fallocate"):
        pytest.skip("no posix_fallocate")
    held = Renderer(scene, threads=2)
    a = held.render(_settings("block_cuts", threads=2, processes=True))
    held.close()

    def no_room(fd, offset, length):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(shared_arrays.os, "posix_fallocate", no_room)
    before = _our_files()
    r = Renderer(scene, threads=2)
    try:
        assert r._blocks.names() == [] and _our_files() == before
        assert shared_arrays.shared_bytes(r.scene.tri_vertices) == 0 and r.scene.tri_vertices.flags.writeable
        b = r.render(_settings("block_cuts", threads=2, processes=True))
        assert len(b.warnings) == 1 and "held in private memory" in b.warnings[0]
        assert b.stats.workers == "2 processes"
        _assert_same(a, b)
    finally:
        r.close()
    assert not a.warnings


@pytest.mark.parametrize("mode", ["block_cuts", "indirect", "adaptive_grid", "lower_bounds"])
def test_held_and_private_scenes_give_the_same_image(scene, mode, small_blocks, monkeypatch, tmp_path):
    cache = dict(visibility_cache_dir=str(tmp_path))
    held = Renderer(scene, threads=2)
    assert held._blocks.names()
    a = held.render(_settings(mode, threads=2, processes=True, **cache))
    held.close()
    monkeypatch.setattr(scene_block, "SCENE_BLOCK", False)
    private = Renderer(scene, threads=2)
    assert private._blocks.names() == []
    b = private.render(_settings(mode, threads=2, processes=True, **cache))
    private.close()
    assert a.stats.workers == b.stats.workers == "2 processes" and not a.warnings and not b.warnings
    _assert_same(a, b)
    assert a.stats.shadow_rays == b.stats.shadow_rays


def test_update_scene_holds_the_new_arrays_in_a_new_block(scene, small_blocks):
    """New materials and lights (the viewport's edits): the new arrays in a
    new block (nothing written into the old views), the old block closed,
    the BVH kept on the first block; the image that of a new Renderer."""
    import dataclasses
    r = Renderer(scene, threads=2)
    try:
        geometry, content = r._blocks.names()
        vertices = r.scene.tri_vertices
        edited = dataclasses.replace(scene, mat_diffuse=np.ascontiguousarray(scene.mat_diffuse[:, ::-1]),
                                     omni_intensity=scene.omni_intensity * np.float32(2.0))
        assert r.update_scene(edited)
        names = r._blocks.names()
        assert names[0] == geometry and names[1] != content
        assert content not in _our_files() and content not in shared_arrays.owned_blocks()
        assert r.scene.tri_vertices.ctypes.data == vertices.ctypes.data   # (the geometry block's)
        for part in (r.scene, r.forest):
            for name, a in _arrays(part).items():
                assert not a.flags.writeable and shared_arrays.shared_bytes(a) == a.nbytes, name
        np.testing.assert_array_equal(r.scene.mat_diffuse, edited.mat_diffuse)
        settings = _settings("block_cuts", threads=2, processes=True)
        a = r.render(settings)
    finally:
        r.close()
    fresh = Renderer(edited, threads=2)
    b = fresh.render(settings)
    fresh.close()
    _assert_same(a, b)
    assert not _our_files() or not set(names) & set(_our_files())


def test_a_renderer_in_threads_keeps_private_arrays(scene, small_blocks, monkeypatch):
    """Renderer(processes=False), as render() makes it for settings in
    threads: no block (it would be a second copy beside the caller's
    scene), the arrays the caller's, and the image that of a held scene."""
    r = Renderer(scene, threads=2, processes=False)
    try:
        assert r._blocks.names() == [] and not r.scene_warnings
        assert r.scene.tri_vertices.flags.writeable and shared_arrays.shared_bytes(r.scene.tri_vertices) == 0
    finally:
        r.close()
    made = []
    real = scene_block.SceneBlocks.__init__

    def spy(self, enabled):
        made.append(enabled)
        real(self, enabled)

    monkeypatch.setattr(scene_block.SceneBlocks, "__init__", spy)
    threads = render(scene, _settings("block_cuts", threads=2, processes=False))
    procs = render(scene, _settings("block_cuts", threads=2, processes=True))
    assert made == [False, True]
    assert threads.stats.workers != procs.stats.workers == "2 processes"
    _assert_same(threads, procs)


def test_render_gives_up_the_callers_arrays_during_the_render(small_blocks):
    """render(give_up_scene=True) (the add-on's exported scene): once the
    Renderer holds the scene, the caller's arrays are the blocks' views and
    its private copies are freed (weak references dead) while the render
    runs; the values are the same, the image that of a render that keeps
    them, and the views stay readable after the Renderer is closed."""
    scene = testscenes.room_with_point_lights(400, 48, 36)
    kept = {k: v.copy() for k, v in _arrays(scene).items()}
    assert {"tri_vertices", "tri_normals", "omni_position"} <= set(kept)
    settings = _settings("block_cuts", threads=2, processes=True)
    expected = render(scene, settings)
    assert all(shared_arrays.shared_bytes(getattr(scene, k)) == 0 for k in kept)   # (by default: its own)
    originals = {k: weakref.ref(getattr(scene, k)) for k in kept}
    during = []

    def progress(fraction, tile=None, result=None):
        gc.collect()
        during.append(([k for k, ref in originals.items() if ref() is not None],
                       [k for k in kept if not shared_arrays.in_kept_block(getattr(scene, k))]))

    got = render(scene, settings, progress=progress, give_up_scene=True)
    assert during and all(alive == [] and private == [] for alive, private in during), during[:1]
    _assert_same(expected, got)
    for k, v in kept.items():
        a = getattr(scene, k)
        assert not a.flags.writeable, k
        np.testing.assert_array_equal(a, v)      # (read after close: the views keep their pages)
    assert not shared_arrays.in_kept_block(scene.tri_vertices)   # (closed with the Renderer)


def test_giving_up_without_blocks_leaves_the_scene_as_it_is(small_blocks):
    """In threads (no blocks) give_up_scene changes nothing."""
    scene = testscenes.room_with_point_lights(100, 24, 18)
    arrays = _arrays(scene)
    render(scene, _settings("block_cuts", threads=2, processes=False), give_up_scene=True)
    assert all(getattr(scene, k) is v and v.flags.writeable for k, v in arrays.items())
