"""Worker set-ups in shared memory (shared_arrays.py, workers.pickle_setup):
the workers view one block instead of holding copies, render the image of
threads, and a block that cannot be made falls back to copies."""

import os
import pickle

import numpy as np
import pytest

from lightcuts_core import shared_arrays, testscenes, workers
from lightcuts_core.render import Renderer, RenderSettings

from test_workers import MODES, _assert_same, _settings


@pytest.fixture(scope="module")
def scene():
    return testscenes.room_with_point_lights(400, 48, 36)


def _setup(scene):
    renderer = Renderer(scene, threads=1)
    return workers.WorkerSetup(scene, renderer.forest, None, None, renderer.offset_scale)


def _block_exists(name):
    return os.path.exists(os.path.join("/dev/shm", name))


def test_arrays_come_back_as_read_only_views_of_one_block():
    big = np.arange(50_000, dtype=np.float32).reshape(-1, 2)
    ints = np.arange(30_000, dtype=np.int64)[::3]          # not contiguous: copied in order
    small = np.ones(3)
    packed = shared_arrays.SharedPickle({"big": big, "ints": ints, "small": small, "again": big},
                                        min_bytes=1024)
    try:
        assert packed.n_arrays == 2 and packed.nbytes == big.nbytes + ints.nbytes
        assert len(packed.payload) < 4096                     # references, not values
        out = shared_arrays.loads(packed.payload)
        np.testing.assert_array_equal(out["big"], big)
        np.testing.assert_array_equal(out["ints"], ints)
        np.testing.assert_array_equal(out["small"], small)
        assert out["again"] is out["big"]                     # (pickle's memo: one view)
        assert shared_arrays.shared_bytes(out["big"]) == big.nbytes
        assert shared_arrays.shared_bytes(out["ints"]) == ints.nbytes
        assert shared_arrays.shared_bytes(out["small"]) == 0 and shared_arrays.shared_bytes(big) == 0
        with pytest.raises(ValueError):
            out["big"][0, 0] = 1.0                           # a write would reach every worker
        del out
    finally:
        shared_arrays.release()
        packed.close()
    assert shared_arrays.mapped_blocks() == []
    if os.path.isdir("/dev/shm"):
        assert not any(n.startswith(f"lc{os.getpid():x}_") for n in os.listdir("/dev/shm"))


def test_a_block_that_cannot_be_reserved_falls_back_to_copies(scene, monkeypatch):
    """/dev/shm too small (posix_fallocate: ENOSPC): the set-up is pickled
    by value, no block is left behind, the render still uses processes."""
    if not hasattr(os, "posix_fallocate"):
        pytest.skip("no posix_fallocate")
    created = []
    real = shared_arrays.np.ndarray

    def no_room(fd, offset, length):
        created.append(length)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(shared_arrays.os, "posix_fallocate", no_room)
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1)
    message, packed = workers.pickle_setup(_setup(scene))
    assert created and packed is None and message[0] == "setup"
    copy = pickle.loads(message[1])
    np.testing.assert_array_equal(copy.scene.tri_vertices, scene.tri_vertices)
    assert shared_arrays.mapped_blocks() == []
    if os.path.isdir("/dev/shm"):
        assert not any(n.startswith(f"lc{os.getpid():x}_") for n in os.listdir("/dev/shm"))
    procs = Renderer(scene, threads=2).render(_settings("block_cuts", threads=2))
    # (the Renderer's scene too stays private: scene_block.py, with its warning)
    assert procs.stats.workers == "2 processes"
    assert len(procs.warnings) == 1 and "held in private memory" in procs.warnings[0]
    assert "No space left" in procs.warnings[0]
    assert real is shared_arrays.np.ndarray


def test_workers_view_the_set_up_in_shared_memory_not_copies(scene, monkeypatch):
    """Each worker's set-up arrays (after it built its BVH) lie in the
    shared block: none private with every array shared; with sharing off
    every byte is a private copy."""
    setup = _setup(scene)
    parent_shared, total = workers.setup_array_bytes(setup)
    assert parent_shared == 0 and total > 0
    pool = workers.shared_pool(2)
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1)
    for pid, shared, private, _ in pool.probe(setup):
        assert (shared, private) == (total, 0), pid
    monkeypatch.setattr(workers, "SHARE_MEMORY", False)
    for pid, shared, private, _ in pool.probe(setup):
        assert (shared, private) == (0, total), pid
    monkeypatch.setattr(workers, "SHARE_MEMORY", True)
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1 << 16)   # (the default: the large arrays)
    big = sum(a.nbytes for part in (scene, setup.forest) for a in vars(part).values()
              if isinstance(a, np.ndarray) and a.nbytes >= 1 << 16)
    for pid, shared, private, memory in pool.probe(setup):
        assert shared == big and shared + private == total, pid
        if os.path.exists("/proc/self/smaps_rollup"):   # (the worker's own figures, its BVH built)
            assert memory["rss"] >= memory["pss"] > 0 and memory["private"] > 0
    # the workers dropped the set-up and unmapped the blocks: none is left
    # (an idle worker holds no scene)
    if os.path.isdir("/dev/shm"):
        assert not any(n.startswith(f"lc{os.getpid():x}_") for n in os.listdir("/dev/shm"))
        monkeypatch.setattr(workers, "SHARE_MEMORY", False)
        pool.probe(_setup(testscenes.tiny_scene()))   # (a round trip: the drops before it are done)
        for w in pool.workers:
            with open(f"/proc/{w.proc.pid}/maps") as f:
                assert "/dev/shm/lc" not in f.read(), w.proc.pid


@pytest.mark.parametrize("mode", sorted(MODES))
def test_workers_on_shared_arrays_give_the_image_of_threads(scene, mode, tmp_path, monkeypatch):
    """Every array of the set-up shared (even the small ones, read-only in
    the workers): the image of threads, every mode."""
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1)
    cache = dict(visibility_cache_dir=str(tmp_path))
    procs = Renderer(scene, threads=2).render(_settings(mode, threads=2, processes=True, **cache))
    threads = Renderer(scene, threads=2).render(_settings(mode, threads=2, processes=False, **cache))
    assert procs.stats.workers == "2 processes" and not procs.warnings
    _assert_same(procs, threads)
    assert procs.stats.shadow_rays == threads.stats.shadow_rays


def test_a_textured_scene_on_shared_arrays_gives_the_image_of_threads(monkeypatch):
    """Node programs, image textures (their pixels read-only views in the
    workers; mip levels built there on first need) and corner attributes:
    the image of threads."""
    from test_shader_nodes import _plane_scene, _ridges, _textured_program, checker
    from lightcuts_core.textures import ImageTexture
    scene = _plane_scene(_textured_program(True), [ImageTexture("c", checker(8)), ImageTexture("n", _ridges())])
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1)
    kw = dict(tile_size=8, threads=2, visibility_grid=False)
    procs = Renderer(scene, threads=2).render(RenderSettings(processes=True, **kw))
    threads = Renderer(scene, threads=2).render(RenderSettings(processes=False, **kw))
    assert procs.stats.workers == "2 processes" and not procs.warnings
    _assert_same(procs, threads)


def test_shared_memory_that_fails_otherwise_falls_back_to_copies(scene, monkeypatch):
    """Any failure to make the block (here the resource tracker of an
    embedding application that cannot start): copies, the render in
    processes, no warning; a set-up that cannot be pickled still says so."""
    def broken(*args, **kwargs):
        raise RuntimeError("resource tracker could not start")

    monkeypatch.setattr(shared_arrays, "SharedPickle", broken)
    message, packed = workers.pickle_setup(_setup(scene))
    assert packed is None and pickle.loads(message[1]).scene.n_triangles == scene.n_triangles
    procs = Renderer(scene, threads=2).render(_settings("block_cuts", threads=2))
    # (the Renderer's scene stays private, with a warning: scene_block.py)
    assert procs.stats.workers == "2 processes"
    assert len(procs.warnings) == 1 and "held in private memory" in procs.warnings[0]
    assert "resource tracker could not start" in procs.warnings[0]
    unpicklable = _setup(scene)
    unpicklable.refiner = lambda: None
    with pytest.raises(workers.WorkerError, match="cannot be sent"):
        workers.pickle_setup(unpicklable)
