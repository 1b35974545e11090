"""Tiles and frames on a Dask cluster (cluster.py) against the local render:
the same image bit for bit, a worker killed mid-render, cancel, and an
animation whose visibility grid is built once and shared by its frames."""

import dataclasses
import os
import signal
import time

import numpy as np
import pytest

pytest.importorskip("distributed", reason='dask.distributed is not installed: pip install '
                                          '"lightcuts-blender[cluster]" (make test installs it)')

from lightcuts_core import cluster, testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402

FIELDS = ("radiance", "alpha", "cut_size", "shadow_rays", "error_bound", "block_size")
SCHEDULER = "local:2"


def _assert_same(a, b):
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    if a.indirect is not None or b.indirect is not None:
        np.testing.assert_array_equal(a.indirect, b.indirect)


# How long a restarted worker (a new process importing numpy, embreex, dask
# and the engine) may take to join: generous, because a loaded machine (the
# checkpoint run at load 13 on 2 cores took > 120 s) is not the engine's
# failure. Not a timing assertion.
WORKER_START_S = 600


@pytest.fixture(scope="module")
def client():
    c = cluster.connect(SCHEDULER)
    c.wait_for_workers(2, timeout=WORKER_START_S)
    yield c
    cluster.close_clients()  # (the rest of the suite runs without the local cluster's processes)


@pytest.fixture(scope="module")
def scene():
    return testscenes.room_with_point_lights(400, 48, 36)


def _local(scene, settings):
    return Renderer(scene, threads=1).render(dataclasses.replace(settings, scheduler=None, threads=1))


def _worker_pids(client):
    return client.run(os.getpid)


def test_parse_scheduler():
    assert cluster.parse_scheduler("local:3") == ("local", 3)
    assert cluster.parse_scheduler("tcp://10.0.0.5:8786") == ("address", "tcp://10.0.0.5:8786")
    for bad in ("local:0", "local:x", "10.0.0.5:8786", ""):
        with pytest.raises(ValueError):
            cluster.parse_scheduler(bad)
    with pytest.raises(ValueError):
        RenderSettings(scheduler="nowhere").validate()


def test_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(cluster.ClusterError, match="cannot reach the Dask scheduler"):
        old = cluster.CONNECT_TIMEOUT
        cluster.CONNECT_TIMEOUT = 2
        try:
            cluster.connect("tcp://127.0.0.1:9")
        finally:
            cluster.CONNECT_TIMEOUT = old


@pytest.mark.parametrize("mode", [dict(), dict(block_cuts=False, indirect=True, vpl_count=512)],
                         ids=["block_cuts_grid", "per_pixel_indirect"])
def test_cluster_gives_the_local_image(client, scene, mode, tmp_path):
    settings = RenderSettings(tile_size=16, visibility_cache_dir=str(tmp_path), scheduler=SCHEDULER, **mode)
    renderer = Renderer(scene, threads=1)
    res = renderer.render(settings)
    assert not res.warnings, res.warnings
    assert res.stats.workers == "cluster local:2 (2 workers)"
    assert res.stats.tiles_done == res.stats.tiles == 9
    assert res.stats.worker_cpu_seconds > 0
    _assert_same(res, _local(scene, settings))
    # the set-up went once per render (scattered), the tiles as tasks
    stats = renderer.tile_runner.stats
    assert stats.setup_bytes > scene.tri_vertices.nbytes and stats.scatter_seconds > 0


def test_a_killed_worker_tiles_rerun_elsewhere(client, scene, tmp_path):
    settings = RenderSettings(tile_size=6, visibility_cache_dir=str(tmp_path), scheduler=SCHEDULER)
    pids = _worker_pids(client)
    killed = []

    def progress(fraction, tile):
        if not killed:  # after the first tile, while the others are in flight on both workers
            victim = sorted(pids)[0]
            os.kill(pids[victim], signal.SIGKILL)
            killed.append(victim)

    res = Renderer(scene, threads=1).render(settings, progress=progress)
    assert killed
    assert not res.warnings, res.warnings            # the cluster finished it, not a fallback to threads
    assert res.stats.tiles_done == res.stats.tiles == 48
    _assert_same(res, _local(scene, settings))
    client.wait_for_workers(2, timeout=WORKER_START_S)
    assert pids[killed[0]] not in _worker_pids(client).values()  # (it really died; its nanny started another)


def test_cancel_cancels_every_future_and_leaves_no_worker_busy(client, tmp_path, monkeypatch):
    # Slow tiles (exact render of 3,000 lights, seconds each): cancel after
    # the first one, while the second worker's and the first's next are running.
    # (How long the render takes to return is bounded by cancel_futures'
    # CANCEL_GRACE, tested on its own below; no clock is asserted here: the
    # machine is shared.)
    calls = []
    real_cancel = cluster.cancel_futures

    def spying(client_, futures, prefix):
        calls.append(len(futures))
        return real_cancel(client_, futures, prefix)

    monkeypatch.setattr(cluster, "cancel_futures", spying)
    slow = testscenes.room_with_point_lights(3000, 48, 36)
    settings = RenderSettings(tile_size=24, reference=True, scheduler=SCHEDULER)
    client.wait_for_workers(2, timeout=WORKER_START_S)
    asked = []

    def cancel():
        if asked:
            return True
        return False

    def progress(fraction, tile):
        if not asked:
            asked.append(time.monotonic())

    renderer = Renderer(slow, threads=1)
    res = renderer.render(settings, progress=progress, cancel=cancel)
    assert res.cancelled and asked
    assert 1 <= res.stats.tiles_done < res.stats.tiles == 4
    # (the render cancelled the futures of the tiles not done, through cancel_futures)
    assert calls and sum(calls) >= res.stats.tiles - res.stats.tiles_done, calls
    # (Whether a tile was still running when the grace ended depends on when
    # the scheduler handed the next tile out: racy, so the restart rule is
    # tested on its own below, test_cancel_futures_stops_workers_still_busy.)
    # No task of the render left on the scheduler, none running on a worker.
    left = client.run_on_scheduler(lambda dask_scheduler: [str(k) for k in dask_scheduler.tasks
                                                            if str(k).startswith("lightcuts-tile-")])
    assert left == []
    time.sleep(0.5)
    running = client.run(cluster._running_keys, on_error="ignore")
    assert not any(isinstance(keys, list) and keys for keys in running.values()), running
    client.wait_for_workers(2, timeout=WORKER_START_S)


class _FakeClient:
    """The three calls cancel_futures makes, on workers whose running keys
    are given (a worker that never finishes its tile, one that is idle)."""

    def __init__(self, running):
        self.running, self.cancelled, self.stopped = running, [], []

    def cancel(self, futures, force=False):
        self.cancelled.extend(futures)

    def run(self, function, workers=None, wait=True, on_error="raise"):
        if function is cluster._exit_worker:
            self.stopped.extend(workers)
            return None
        return dict(self.running)


def test_cancel_futures_stops_workers_still_busy(monkeypatch):
    monkeypatch.setattr(cluster, "CANCEL_GRACE", 0.05)
    client = _FakeClient({"tcp://a": ["lightcuts-tile-7"], "tcp://b": [], "tcp://c": ["other-task"]})
    stats = cluster.cancel_futures(client, ["f1", "f2"], "lightcuts-tile-")
    assert client.cancelled == ["f1", "f2"]
    assert client.stopped == ["tcp://a"] and stats.workers_restarted == 1
    idle = _FakeClient({"tcp://a": [], "tcp://b": ["other-task"]})
    stats = cluster.cancel_futures(idle, ["f1"], "lightcuts-tile-")
    assert idle.stopped == [] and stats.workers_restarted == 0


def _moved(scene, dx):
    frame = dataclasses.replace(scene)
    frame.camera_to_world = scene.camera_to_world.copy()
    frame.camera_to_world[0, 3] += dx
    return frame


def _grids_built(client):
    return sum(client.run(lambda: cluster.GRIDS_BUILT).values())


def test_animation_frames_share_one_visibility_grid(client, tmp_path):
    client.wait_for_workers(2, timeout=WORKER_START_S)
    scene = testscenes.room_with_point_lights(60, 32, 24)
    settings = RenderSettings(tile_size=16, visibility_cache_dir=str(tmp_path), scheduler=SCHEDULER,
                              visibility_grid_adaptive=False)   # (the whole grid, one task per scene state)
    frames = [(1, _moved(scene, 0.0)), (2, _moved(scene, 0.3))]
    built0 = _grids_built(client)
    stats = cluster.ClusterStats()
    results = list(cluster.render_frames(frames, settings, stats=stats))
    assert [n for n, _ in results] == [1, 2]
    assert stats.frames == 2 and stats.grids == 1
    assert _grids_built(client) - built0 == 1      # one grid built on the cluster, for both frames
    for (number, res), (_, frame) in zip(results, frames):
        assert res.stats.visibility_grid and not res.warnings
        _assert_same(res, _local(frame, settings))
    assert not np.array_equal(results[0][1].radiance, results[1][1].radiance)  # (the camera moved)
    # A new scene state (a light moved) gets its own grid.
    lit = _moved(scene, 0.0)
    lit.omni_position = scene.omni_position + np.float32(0.05)
    list(cluster.render_frames([(3, lit)], settings, stats=stats))
    assert stats.grids == 1 and _grids_built(client) - built0 == 2


def _read_exr(path):
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(str(path))
    try:
        return inp.read_image("float")
    finally:
        inp.close()


def test_core_command_line_on_the_cluster(client, tmp_path, capsys):
    from lightcuts_core.cli import main
    from lightcuts_core.scene import save_scene
    path = str(tmp_path / "room.npz")
    save_scene(path, testscenes.room_with_point_lights(100, 32, 24))
    common = ["--quiet", "--visibility-grid", "--error", "0.01"]
    os.environ["LIGHTCUTS_CACHE_DIR"] = str(tmp_path / "cache")
    try:
        assert main(["render", path, "-o", str(tmp_path / "cluster.exr"), "--scheduler", SCHEDULER, *common]) == 0
        assert main(["render", path, "-o", str(tmp_path / "local.exr"), "--threads", "1", *common]) == 0
    finally:
        del os.environ["LIGHTCUTS_CACHE_DIR"]
    np.testing.assert_array_equal(_read_exr(tmp_path / "cluster.exr"), _read_exr(tmp_path / "local.exr"))
    capsys.readouterr()
    assert main(["render", path, "-o", str(tmp_path / "bad.exr"), "--scheduler", "nowhere", "--quiet"]) == 2
    assert "expected tcp://HOST:PORT or local:N" in capsys.readouterr().err
    assert not (tmp_path / "bad.exr").exists()


def test_every_worker_killed_the_set_up_is_scattered_again(client, scene, tmp_path):
    """Both workers die after the first tile: Dask loses the scattered
    set-up and cancels the tiles that need it ("already forgotten"); the
    render scatters it again to the restarted workers and finishes on the
    cluster (no fall-back to threads), with the local image. (Last in the
    file: the nannies may take minutes to bring both workers back here.)"""
    settings = RenderSettings(tile_size=6, visibility_cache_dir=str(tmp_path), scheduler=SCHEDULER)
    pids = _worker_pids(client)
    killed = []

    def progress(fraction, tile):
        if not killed:
            for pid in pids.values():
                os.kill(pid, signal.SIGKILL)
            killed.extend(pids)

    res = Renderer(scene, threads=1).render(settings, progress=progress)
    assert killed
    assert not res.warnings, res.warnings
    assert res.stats.tiles_done == res.stats.tiles == 48
    _assert_same(res, _local(scene, settings))
    assert not set(pids.values()) & set(_worker_pids(client).values())  # (they really died)
