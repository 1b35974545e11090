"""The `except Exception` audit of docs/RELIABILITY.md, core side: the
worker set-up that cannot go to shared memory (no room in /dev/shm, no
shared memory here) fell back to a copy per worker in silence; now the
render says so (the image is the same)."""

from lightcuts_core import shared_arrays, testscenes, workers
from lightcuts_core.render import Renderer

from test_workers import _assert_same, _settings

WARNING = "The worker processes received a copy of the scene each, not one in shared memory: OSError"


def _no_shared_memory(*args, **kwargs):
    raise OSError(28, "No space left on device")


def test_pickle_setup_says_why_the_setup_is_copied(monkeypatch):
    scene = testscenes.room_with_point_lights(20, 16, 12)
    renderer = Renderer(scene, threads=1)
    setup = workers.WorkerSetup(scene, renderer.forest, None, None, renderer.offset_scale)
    monkeypatch.setattr(shared_arrays, "SharedPickle", _no_shared_memory)
    notes = []
    message, packed = workers.pickle_setup(setup, shared=True, notes=notes)
    assert packed is None and message[0] == "setup"
    assert notes == [f"{WARNING}: [Errno 28] No space left on device"], notes


def test_a_render_in_worker_processes_without_shared_memory_warns(monkeypatch):
    """Two worker processes, the shared block refused: the render's
    warnings say the set-up was copied, and the image is the threads' one."""
    scene = testscenes.room_with_point_lights(60, 32, 24)
    renderer = Renderer(scene, threads=2)
    try:
        threads = renderer.render(_settings("block_cuts", threads=2, processes=False))
        monkeypatch.setattr(shared_arrays, "SharedPickle", _no_shared_memory)
        copied = renderer.render(_settings("block_cuts", threads=2, processes=True))
    finally:
        renderer.close()
    assert any(w.startswith(WARNING) for w in copied.warnings), copied.warnings
    assert not any("rendered in threads" in w for w in copied.warnings), copied.warnings
    _assert_same(copied, threads)
