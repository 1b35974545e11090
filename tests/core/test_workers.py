"""Tiles in worker processes (workers.py): the same image as in threads and
as in one thread, counted work, Esc, and a render that still finishes when
the workers cannot start or die."""

import io
import os
import pickle
import signal
import sys

import numpy as np
import pytest

from lightcuts_core import testscenes, workers
from lightcuts_core.render import Renderer, RenderSettings

MODES = {
    "block_cuts": dict(),
    "per_pixel": dict(block_cuts=False),
    "reference": dict(reference=True),
    "visibility_grid": dict(visibility_grid=True, visibility_grid_adaptive=False),
    "adaptive_grid": dict(visibility_grid=True),
    "indirect": dict(indirect=True, vpl_count=512),
    "lower_bounds": dict(block_cuts=False, lower_bounds=True),
    "spp_4_gaussian": dict(spp=4, filter="gaussian", filter_width=1.5),
}
FIELDS = ("radiance", "alpha", "cut_size", "shadow_rays", "error_bound", "block_size")


def _settings(mode, **extra):
    base = dict(tile_size=16, visibility_grid=False)
    base.update(MODES[mode])
    base.update(extra)
    return RenderSettings(**base)


def _assert_same(a, b):
    for field in FIELDS:
        if field == "error_bound":
            # (a float32 sum over each pixel's points: with indirect light one
            # pixel of 1,728 once differed by 1 ulp between processes and
            # threads, 2.4e-7 of 1.6, in a clean-clone run; the order of the
            # sum is not fixed there yet. The image itself stays exact.)
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-6, atol=0, err_msg=field)
            continue
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    if a.indirect is not None or b.indirect is not None:
        np.testing.assert_array_equal(a.indirect, b.indirect)


@pytest.fixture(scope="module")
def scene():
    return testscenes.room_with_point_lights(400, 48, 36)


@pytest.mark.parametrize("mode", sorted(MODES))
def test_processes_give_the_image_of_threads_and_of_one_thread(scene, mode, tmp_path):
    cache = dict(visibility_cache_dir=str(tmp_path))
    procs = Renderer(scene, threads=2).render(_settings(mode, threads=2, processes=True, **cache))
    threads = Renderer(scene, threads=2).render(_settings(mode, threads=2, processes=False, **cache))
    one = Renderer(scene, threads=1).render(_settings(mode, threads=1, **cache))
    assert procs.stats.workers == "2 processes" and not procs.warnings
    assert threads.stats.workers == "2 threads" and one.stats.workers == "1 thread"
    assert procs.stats.tiles_done == procs.stats.tiles == 9
    _assert_same(procs, threads)
    _assert_same(procs, one)
    # (the shafts are not counted alike: lower bounds keep their proofs per
    # surface cell in one cache per process, shaftcells.py, so worker
    # processes repeat each other's shafts and threads share theirs, also
    # across renders; the images and rays agree all the same)
    assert procs.stats.shadow_rays == threads.stats.shadow_rays == one.stats.shadow_rays
    if mode == "lower_bounds":
        assert procs.stats.shafts_empty > 0


@pytest.mark.parametrize("mode", ["indirect", "spp_4_gaussian"])
def test_tiles_finishing_in_another_order_give_the_same_image(scene, mode, tmp_path, monkeypatch):
    """Every pass is a function of the tile alone (a pixel's points are
    summed within its tile, in point order), not of which tile a worker
    (or thread) shaded before it nor of the order in which tiles finish:
    the tiles handed to the workers last-first, and to one thread
    last-first, give the image and every pass of one thread in order (with
    indirect light: the clamp's compensation points, cut per point against
    their pixel, pixel_threshold.py). (Bit for bit in every run here, the
    Error Bound too; _assert_same keeps be82074's 1e-6 on that pass until
    the one unexplained 1-ulp difference is understood: docs/PERFORMANCE.md,
    "One image in every worker mode".)"""
    cache = dict(visibility_cache_dir=str(tmp_path))
    expected = Renderer(scene, threads=1).render(_settings(mode, threads=1, **cache))
    run_pool, run_threads = workers.WorkerPool.run, Renderer._run_in_threads

    def reversed_pool(self, setup, tasks, n_tiles, on_done, should_stop):
        last = n_tiles - 1
        left = run_pool(self, setup, lambda i: tasks(last - i), n_tiles,
                        lambda i, *rest: on_done(last - i, *rest), should_stop)
        return [last - i for i in left]

    def reversed_threads(self, tiles, shade, tile_done, should_stop):
        return run_threads(self, list(tiles)[::-1], shade, tile_done, should_stop)

    monkeypatch.setattr(workers.WorkerPool, "run", reversed_pool)
    monkeypatch.setattr(Renderer, "_run_in_threads", reversed_threads)
    procs = Renderer(scene, threads=2).render(_settings(mode, threads=2, processes=True, **cache))
    one = Renderer(scene, threads=1).render(_settings(mode, threads=1, **cache))
    assert procs.stats.workers == "2 processes" and not procs.warnings
    assert procs.stats.tiles_done == expected.stats.tiles == 9
    _assert_same(procs, expected)
    _assert_same(one, expected)


def _block_cuts_setup_and_image_points(scene):
    """(renderer, the worker's set-up of a block-cuts render in one thread,
    the image's primary shading points at pixel centres, their (x, y) of
    shape (N, 2)): a tile's inputs as render() makes them."""
    from lightcuts_core.camera import generate_rays
    from lightcuts_core.refiners import create_refiner, refiner_name
    from lightcuts_core.render import shading_points
    renderer = Renderer(scene, threads=1)
    setup = renderer.light_setup(RenderSettings())
    settings = _settings("block_cuts", threads=1).validate()
    ys, xs = np.divmod(np.arange(scene.width * scene.height), scene.width)
    origin, direction = generate_rays(scene, xs + 0.5, ys + 0.5)
    hit, points = shading_points(scene, renderer.tri_normal_geo, origin, direction,
                                 renderer.tracer.intersect(origin, direction))
    refiner = create_refiner(refiner_name(settings), settings)   # (chosen by the render, not the worker)
    tile_setup = workers.WorkerSetup(setup.scene, setup.forest, None, None, renderer.offset_scale, refiner)
    return renderer, tile_setup, points, np.stack([xs[hit], ys[hit]], axis=1)


def test_a_threads_spare_arrays_do_not_change_its_next_tile(scene):
    """blockcuts keeps each thread's pool and parked arrays for its next
    tile (a worker's, across renders too); their old contents never reach
    a result: the same tile with the spares full of NaN, or of 1e3, gives
    the result of fresh arrays bit for bit."""
    from lightcuts_core import blockcuts
    from lightcuts_core.raytrace import Tracer
    renderer, tile_setup, points, xy = _block_cuts_setup_and_image_points(scene)
    rows = np.flatnonzero((xy[:, 0] < 16) & (xy[:, 1] < 16))       # one 16x16 tile
    task = workers.TileTask(points.take(rows), xy[rows])
    tracer = Tracer(scene.tri_vertices, threads=1)
    blockcuts.release_spares()
    expected = workers.shade_tile(tile_setup, tracer, task)
    n = len(task.points) * 256 * 4
    for value in (np.nan, 1e3):
        pool = [np.full((3, n), value, np.float32)]
        parked = [np.full(n, value if dt is np.float32 else (True if dt is bool else -1), dt)
                  for dt in blockcuts._ParkedBlocks._DTYPES]
        blockcuts._spare.pool, blockcuts._spare.parked = pool, parked
        result = workers.shade_tile(tile_setup, tracer, task)
        # (the tile worked in those arrays and handed them back)
        assert blockcuts._spare.pool[0] is pool[0] and blockcuts._spare.parked[2] is parked[2]
        for field in ("radiance", "cut_size", "shadow_rays", "error_bound", "block_size"):
            np.testing.assert_array_equal(getattr(result, field), getattr(expected, field), err_msg=field)
    blockcuts.release_spares()


def test_workers_proofs_reach_the_next_render(scene):
    """The shaft answers a worker process tests go back with its tiles and
    into the parent's cache (shaftcells.CellShafts.merge): the second render
    of a scene tests fewer shafts than the first (without the merge every
    render's workers start from the same cold copy and test as many), and
    gives the same image."""
    renderer = Renderer(scene, threads=2)
    first = renderer.render(_settings("lower_bounds", threads=2, processes=True))
    cells = renderer.lower_bounds().cells
    assert first.stats.workers == "2 processes" and first.stats.shafts_tested > 0
    assert cells.pair_keys.size > 0 and cells.tested.sum() == cells.pair_keys.size
    second = renderer.render(_settings("lower_bounds", threads=2, processes=True))
    assert second.stats.shafts_tested < first.stats.shafts_tested / 4
    _assert_same(first, second)


def test_work_in_the_workers_is_counted(scene):
    """The renderer counts the workers' rays and CPU: every shadow ray of
    the image plus the camera rays, and Embree CPU within the workers' CPU."""
    renderer = Renderer(scene, threads=2)
    rays0, embree0 = renderer.tracer.rays_traced, renderer.tracer.cpu_seconds
    result = renderer.render(_settings("block_cuts", threads=2))
    assert result.stats.workers == "2 processes"
    camera_rays = scene.width * scene.height
    assert renderer.tracer.rays_traced - rays0 == result.stats.shadow_rays + camera_rays
    embree = renderer.tracer.cpu_seconds - embree0
    assert 0 < embree < renderer.worker_cpu_seconds


def test_cancel_stops_the_workers_and_keeps_the_finished_tiles(scene):
    renderer = Renderer(scene, threads=2)
    partial = renderer.render(_settings("block_cuts", threads=2, tile_size=8), cancel=lambda: True)
    assert partial.cancelled and partial.stats.workers == "2 processes"
    # stopped at the first finished tile: at most the tiles in flight
    assert 1 <= partial.stats.tiles_done <= 2 * workers.TILES_PER_WORKER < partial.stats.tiles
    full = renderer.render(_settings("block_cuts", threads=2, tile_size=8))
    assert not full.cancelled and full.stats.tiles_done == full.stats.tiles
    done = partial.alpha > 0
    assert done.any() and not done.all()
    np.testing.assert_array_equal(partial.radiance[done], full.radiance[done])


def test_a_worker_that_dies_leaves_the_render_to_threads(scene):
    renderer = Renderer(scene, threads=2)
    expected = Renderer(scene, threads=1).render(_settings("block_cuts", threads=1, tile_size=8))
    killed = []

    def progress(fraction, tile):
        if not killed:  # after the first tile: kill a worker while it has tiles
            pool = workers.shared_pool(2)
            os.kill(pool.workers[0].proc.pid, signal.SIGKILL)
            killed.append(1)

    result = renderer.render(_settings("block_cuts", threads=2, tile_size=8), progress=progress)
    assert killed and not result.cancelled
    assert result.stats.tiles_done == result.stats.tiles
    assert result.stats.workers == "2 threads"
    assert len(result.warnings) == 1 and "rendered in threads" in result.warnings[0]
    assert "exited" in result.warnings[0]
    _assert_same(result, expected)
    # the next render starts new workers
    again = renderer.render(_settings("block_cuts", threads=2, tile_size=8))
    assert again.stats.workers == "2 processes" and not again.warnings
    _assert_same(again, expected)


def test_without_a_python_interpreter_the_render_uses_threads(scene, monkeypatch):
    """An application whose sys.executable is not Python (it would start
    itself, not a worker): a warning, and the image in threads."""
    workers.close_shared_pool()
    monkeypatch.setattr(sys, "executable", "/opt/blender/blender")
    result = Renderer(scene, threads=2).render(_settings("block_cuts", threads=2))
    assert result.stats.workers == "2 threads"
    assert len(result.warnings) == 1 and "no Python interpreter" in result.warnings[0]
    monkeypatch.undo()
    _assert_same(result, Renderer(scene, threads=1).render(_settings("block_cuts", threads=1)))


def test_worker_answers_setup_and_tiles_and_reports_a_failing_tile(scene):
    """The worker's side of the pipe, in this process: a tile's result is
    the one of shade_tile, CPU and rays are cumulative, a tile that raises
    is answered with its traceback (the worker goes on), and after "drop"
    the worker holds no set-up."""
    from lightcuts_core.raytrace import Tracer
    # all shading points of the image as one tile
    renderer, tile_setup, points, xy = _block_cuts_setup_and_image_points(scene)
    bad_points = points.take(np.arange(3))
    bad_points.position = bad_points.position[:1]  # mismatched arrays: the tile raises
    inp = io.BytesIO()
    task, bad_task = workers.TileTask(points, xy), workers.TileTask(bad_points, xy[:3])
    for message in (("setup", tile_setup), ("tile", 0, task), ("tile", 1, bad_task),
                    ("setup", tile_setup),  # (a new tracer)
                    ("tile", 2, task), ("drop",), ("tile", 3, task), ("exit",)):
        pickle.dump(message, inp)
    inp.seek(0)
    out = io.BytesIO()
    workers._serve(inp, out)
    out.seek(0)
    replies = []
    while True:
        try:
            replies.append(pickle.load(out))
        except EOFError:
            break
    assert [r[0] for r in replies] == ["ready", "done", "error", "done", "error"]
    first, failed, third, dropped = replies[1:]
    assert failed[1] == 1 and "Traceback" in failed[2]
    assert dropped[1] == 3 and "before any set-up" in dropped[2]  # (the set-up was dropped)
    expected = workers.shade_tile(tile_setup, Tracer(scene.tri_vertices, threads=1), task)
    assert tile_setup.refiner.name == "block" and expected.block_size is not None
    for reply in (first, third):
        np.testing.assert_array_equal(reply[2].radiance, expected.radiance)
        np.testing.assert_array_equal(reply[2].cut_size, expected.cut_size)
    # rays, cumulative over the tracers of both set-ups
    assert third[5] == 2 * first[5] == 2 * int(expected.shadow_rays.sum())
    assert third[3] >= first[3] > 0 and third[4] >= first[4] > 0  # CPU and Embree CPU, cumulative


def test_the_benchmarks_count_the_workers_cpu():
    """bench's CPU / Embree CPU with worker processes counts their CPU (this
    process alone spends less than the workers' Embree time), and
    bench_workers renders the same image in all three modes."""
    from tools.bench import core as bench, workers as bench_workers
    buf = io.StringIO()
    rows = bench.run([200], 160, 96, ref_pixels=64, error=0.02, max_cut=1000, threads=2, repeat=1, out=buf)
    assert rows[0]["stats"].workers == "2 processes" and "(whole render, 2 processes)" in buf.getvalue()
    assert rows[0]["cpu"] >= rows[0]["embree_cpu"] > 0
    buf = io.StringIO()
    med = bench_workers.run(200, 160, 96, threads=2, repeat=1, out=buf)
    text = buf.getvalue()
    assert "IMAGE DIFFERS" not in text and "processes against threads" in text
    assert text.count("2 processes") >= 2 and set(med) == {"1 thread", "2 threads", "2 processes"}
    for wall, cpu, embree in med.values():
        assert wall > 0 and cpu >= embree > 0


def test_renders_in_two_threads_share_the_workers_one_at_a_time(scene):
    """Two renders started at once from two threads (a script, say) both
    use the pool, one after the other, and both images are right."""
    import threading
    expected = Renderer(scene, threads=1).render(_settings("block_cuts", threads=1, tile_size=8))
    results = {}

    def render(key):
        results[key] = Renderer(scene, threads=2).render(_settings("block_cuts", threads=2, tile_size=8))

    threads = [threading.Thread(target=render, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert sorted(results) == [0, 1]
    for result in results.values():
        assert result.stats.workers == "2 processes" and not result.warnings
        _assert_same(result, expected)


def test_each_render_sends_its_set_up_and_the_workers_drop_it_at_the_end(scene, monkeypatch):
    sent = []
    real = workers._Worker.send

    def spy(self, message):
        sent.append((self.index, message[0]))
        return real(self, message)

    monkeypatch.setattr(workers._Worker, "send", spy)
    renderer = Renderer(scene, threads=2)
    for _ in range(2):
        renderer.render(_settings("block_cuts", threads=2))
    for index in range(2):
        kinds = [k for i, k in sent if i == index]
        # setup, its tiles, drop -- twice (an idle worker holds no scene)
        assert kinds[0] == "setup" and kinds.count("setup") == 2 and kinds.count("drop") == 2
        assert kinds[-1] == "drop" and kinds[kinds.index("drop") + 1] == "setup"
        assert set(kinds) == {"setup", "tile", "drop"}


def test_workers_that_would_not_fit_in_memory_leave_the_render_to_threads(scene, monkeypatch):
    """Each worker holds a copy of the scene and its own BVH: when the
    workers would take more than half of the available memory, the render
    uses threads (one copy) and says why."""
    renderer = Renderer(scene, threads=2)
    setup = workers.WorkerSetup(scene, renderer.forest, None, None, renderer.offset_scale)
    workers.check_memory(2, setup)  # a small scene fits this machine
    monkeypatch.setattr(workers, "available_memory", lambda: 200 << 20)
    with pytest.raises(workers.WorkerError, match="GiB"):
        workers.check_memory(2, setup)  # 2 x 150 MiB > half of 200 MiB
    result = Renderer(scene, threads=2).render(_settings("block_cuts", threads=2))
    assert result.stats.workers == "2 threads"
    assert len(result.warnings) == 1 and "would need about" in result.warnings[0]
    _assert_same(result, Renderer(scene, threads=1).render(_settings("block_cuts", threads=1)))
    monkeypatch.setattr(workers, "available_memory", lambda: None)  # (cannot be read: no check)
    assert Renderer(scene, threads=2).render(_settings("block_cuts", threads=2)).stats.workers == "2 processes"


def test_a_render_reports_the_cpu_its_workers_spent(scene, monkeypatch):
    """stats.worker_cpu_seconds: what the benchmarks add to this process's
    CPU time (bench_extensions, the add-on's bench_gi against Cycles)."""
    renderer = Renderer(scene, threads=2)
    before = renderer.worker_cpu_seconds
    procs = renderer.render(_settings("block_cuts", threads=2))
    assert procs.stats.worker_cpu_seconds == pytest.approx(renderer.worker_cpu_seconds - before)
    assert procs.stats.worker_cpu_seconds > 0
    threads = renderer.render(_settings("block_cuts", threads=2, processes=False))
    assert threads.stats.worker_cpu_seconds == 0
    # bench_extensions' CPU column with this process's clock stopped: the
    # workers' CPU alone, more than 0
    from tools.bench import extensions as bench_extensions
    monkeypatch.setattr(bench_extensions.time, "process_time", lambda: 0.0)
    buf = io.StringIO()
    bench_extensions.run(["room"], 160, 96, 64, 0.02, out=buf, modes=["block cuts"])
    cpu = float(buf.getvalue().split("| cpu")[1].split("s (")[0])
    assert cpu > 0


def test_esc_stops_a_long_tile_by_stopping_its_workers():
    """A tile far longer than the cancel grace: Esc gives it up and stops
    the workers (a thread could not be stopped), so the render returns at
    once; the next render starts new workers and is complete."""
    import time
    scene = testscenes.room_with_point_lights(20000, 128, 64)
    renderer = Renderer(scene, threads=2)
    # error 0 and every light in the cut: each 64x64 tile traces 4,096 x
    # 20,000 shadow rays (more than a minute here)
    slow = RenderSettings(threads=2, tile_size=64, error=0.0, max_cut=100000, visibility_grid=False,
                          block_cuts=False)
    t0 = time.perf_counter()
    stopped = renderer.render(slow, cancel=lambda: True)
    elapsed = time.perf_counter() - t0
    assert stopped.cancelled and stopped.stats.tiles_done == 0
    assert elapsed < 10 * workers.CANCEL_GRACE + 5, elapsed
    full = renderer.render(_settings("block_cuts", threads=2, tile_size=32))
    assert full.stats.workers == "2 processes" and full.stats.tiles_done == full.stats.tiles == 8


def test_a_set_up_that_cannot_be_pickled_leaves_the_render_to_threads():
    """Something in the scene that cannot go to a worker (here a function
    attached to it): a warning, the render in threads, the right image."""
    scene = testscenes.room_with_point_lights(400, 48, 36)
    expected = Renderer(scene, threads=1).render(_settings("block_cuts", threads=1))
    scene.note = lambda: None  # (pickle cannot send a lambda)
    result = Renderer(scene, threads=2).render(_settings("block_cuts", threads=2))
    assert result.stats.workers == "2 threads"
    assert len(result.warnings) == 1 and "cannot be sent" in result.warnings[0]
    _assert_same(result, expected)
    again = Renderer(testscenes.room_with_point_lights(400, 48, 36), threads=2).render(
        _settings("block_cuts", threads=2))
    assert again.stats.workers == "2 processes"
