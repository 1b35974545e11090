"""Tiles and whole frames on a Dask cluster (dask.distributed), beyond the
cores of one machine.

Optional: ``pip install "lightcuts-blender[cluster]"`` (or ``make cluster``)
installs dask and distributed; without them only this module's imports
fail, with a message that says how to install them.

Scheduler addresses (``RenderSettings.scheduler``, ``--scheduler``):

- ``tcp://HOST:8786``: a running ``dask scheduler``; its workers (``dask
  worker tcp://HOST:8786 --nthreads 1``) need this package installed, the
  same version as the client.
- ``local:N``: a ``LocalCluster`` of N worker processes on this machine,
  one thread each, started at the first render and kept for the process.

One frame (``Renderer.render`` with ``settings.scheduler``): the client
traces the camera rays and builds (or loads from the cache) the light
trees and the visibility grid as for a local render; the set-up (scene,
forest, visibility grid, shaft BVH, shadow offset) is scattered to every
worker once per render (``Client.scatter(broadcast=True)``: the client
sends one copy, the workers copy it among themselves); each worker builds
its Embree BVH once per set-up. The tiles are Dask tasks, at most
TILES_PER_THREAD per worker thread in flight, submitted in tile order; their
CutResults stream back and are written as with local worker processes
(progress per tile). Cancel (Esc, Ctrl-C) cancels every future; tiles still
running CANCEL_GRACE seconds later have their workers restarted (Dask
cannot stop a running task), so no worker stays busy. A worker lost
mid-render: Dask re-runs its tiles on the others; if the workers that
died held every copy of the set-up (the others had not copied it yet, or
all died), Dask forgets it and cancels the tiles needing it, so the render
scatters it again (at most SETUP_RESCATTERS times) and re-runs them. The image equals the
local render's bit for bit: the same tiles through the same code
(workers.shade_tile) with the same inputs.

Animations (``render_frames``): each frame is exported by the client and
sent as one task; the worker builds the frame's BVH and light trees and
renders it in one thread. The visibility grid is view independent: one
grid task per scene state (the triangles, the lights and the seed, hashed
in the client), its result kept on the cluster and handed to every frame
of that state, on whatever worker it runs; with a shared cache folder
(``visibility_cache_dir`` or ``$LIGHTCUTS_CACHE_DIR`` on storage every
worker mounts) it is also kept across renders, keyed as for local renders.
With the adaptive grid (``visibility_grid_adaptive``, visgrid_frame.py) each
frame builds the cells its view needs, and the frames share the cells
through that cache folder instead.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import sys
import threading
import time
import uuid

from .workers import WorkerError

TILES_PER_THREAD = 2     # tiles in flight per worker thread (one running, one waiting)
POLL_SECONDS = 0.1       # the render loop checks cancel at least this often
CANCEL_GRACE = 1.0       # after cancel, seconds running tiles may take before their workers are restarted
NO_WORKERS_TIMEOUT = 60.0  # seconds without any worker before a render gives up (ClusterError)
SETUP_RESCATTERS = 3     # times a render scatters its set-up again after the workers holding it died
CONNECT_TIMEOUT = 30.0   # seconds to reach a scheduler
FRAMES_PER_THREAD = 2    # frames in flight per worker thread (render_frames)

INSTALL_HINT = ('the cluster engine needs dask.distributed: pip install "lightcuts-blender[cluster]" '
                '(or make cluster)')


class ClusterError(WorkerError):
    """The scheduler cannot be reached, the cluster lost every worker, or a
    task failed on it."""


def _distributed():
    try:
        import distributed
    except ImportError as exc:
        raise ClusterError(INSTALL_HINT) from exc
    return distributed


def available() -> bool:
    """True when dask.distributed can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def parse_scheduler(text: str) -> tuple:
    """'local:N' -> ('local', N); 'tcp://HOST:PORT' (any Dask address with a
    protocol) -> ('address', text). ValueError for anything else."""
    text = (text or "").strip()
    if text.startswith("local:"):
        try:
            n = int(text[6:])
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"--scheduler {text!r}: local:N needs a number of workers N >= 1")
        return "local", n
    if "://" in text and text.split("://", 1)[1]:
        return "address", text
    raise ValueError(f"--scheduler {text!r}: expected tcp://HOST:PORT or local:N")


# -- the client -----------------------------------------------------------------

_CLIENTS: dict = {}
_CLIENTS_LOCK = threading.Lock()


def connect(scheduler: str):
    """The distributed.Client of `scheduler` (module docstring), made at
    the first call and kept for the process. ClusterError when it cannot be
    reached or started."""
    kind, value = parse_scheduler(scheduler)
    with _CLIENTS_LOCK:
        entry = _CLIENTS.pop(scheduler, None)
        if entry is not None:
            if entry[0].status == "running":
                _CLIENTS[scheduler] = entry
                return entry[0]
            if entry[1] is not None:  # (a closed client's local cluster goes too)
                entry[1].close()
        distributed = _distributed()
        cluster = None
        try:
            if kind == "local":
                _workers_skip_main_script()
                # One thread per worker (numpy work in threads is serialised
                # by Python's lock, workers.py); the dashboard on any free port.
                cluster = distributed.LocalCluster(n_workers=value, threads_per_worker=1, processes=True,
                                                   dashboard_address=":0", silence_logs=40,
                                                   env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                                                        "MKL_NUM_THREADS": "1"})
                client = distributed.Client(cluster, timeout=CONNECT_TIMEOUT)
            else:
                client = distributed.Client(value, timeout=CONNECT_TIMEOUT)
        except Exception as exc:  # (OSError, TimeoutError, ...): one clear message
            if cluster is not None:
                cluster.close()
            raise ClusterError(f"cannot reach the Dask scheduler {scheduler}: {type(exc).__name__}: {exc}") from exc
        _CLIENTS[scheduler] = (client, cluster)
        return client


def _workers_skip_main_script() -> None:
    """multiprocessing's spawn (the local cluster's worker processes) runs
    the parent's main script again in every new process when the script is
    a file (a console script such as lightcuts-render, which imports the
    add-on and Blender's bpy, which a plain process cannot import); the
    workers need only the core. Without the script's __file__, spawn does
    not run it (modules run with python -m are imported by name instead,
    and guard their main code). For the whole process: the nannies start
    new workers (after a cancel) at any time."""
    import sys
    main = sys.modules.get("__main__")
    if main is not None and getattr(main, "__spec__", None) is None and hasattr(main, "__file__"):
        if os.path.basename(main.__file__).startswith("lightcuts"):
            del main.__file__


def close_clients() -> None:
    """Close every client and the local clusters this process started."""
    with _CLIENTS_LOCK:
        for client, cluster in _CLIENTS.values():
            try:
                client.close()
                if cluster is not None:
                    cluster.close()
            except Exception as exc:  # pragma: no cover - best effort at exit, said
                cleanup_failed("closing the Dask client or local cluster at exit", exc)
        _CLIENTS.clear()


def cleanup_failed(what: str, exc: BaseException) -> None:
    """One line on stderr for a best-effort clean-up that failed (the
    cluster gone meanwhile, a closed connection): the render's result does
    not depend on it, but it is said, not dropped."""
    print(f"lightcuts: warning: {what} failed: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)


atexit.register(close_clients)


# -- the worker's side ------------------------------------------------------------

_STATE: dict = {}          # set-up key -> Tracer (one set-up at a time per worker)
_STATE_LOCK = threading.Lock()
GRIDS_BUILT = 0            # visibility grids this worker built (not loaded from a cache)


def _tracer_for(setup_key: str, setup):
    """The worker's Embree BVH of the set-up's triangles, built at its
    first tile (an earlier set-up's is dropped)."""
    from .raytrace import Tracer
    with _STATE_LOCK:
        tracer = _STATE.get(setup_key)
        if tracer is None:
            _drop_state()
            tracer = _STATE[setup_key] = Tracer(setup.scene.tri_vertices, threads=1)
        return tracer


def _drop_state() -> None:
    for tracer in _STATE.values():
        tracer.close()
    _STATE.clear()


def drop_worker_state() -> None:
    """Run on every worker at the end of a render (client.run)."""
    with _STATE_LOCK:
        _drop_state()


def _tile_task(setup_key: str, setup, task):
    """One tile on a worker: (CutResult, thread CPU s, Embree CPU s, rays)."""
    from .workers import shade_tile_counted
    cpu0 = time.thread_time()
    tracer = _tracer_for(setup_key, setup)
    embree0, rays0 = tracer.cpu_seconds, tracer.rays_traced
    result = shade_tile_counted(setup, tracer, task)
    return (result, time.thread_time() - cpu0, tracer.cpu_seconds - embree0, tracer.rays_traced - rays0)


def _grid_task(scene, seed: int, cache_dir):
    """The view-independent visibility grid of a scene state, built on a
    worker (its own BVH and light forest) or loaded from the cache folder."""
    global GRIDS_BUILT
    from .lightforest import LightForest
    from .raytrace import Tracer
    from .visgrid import VisibilityGrid
    tracer = Tracer(scene.tri_vertices, threads=1)
    try:
        forest = LightForest.build(scene, seed=seed)
        grid = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=cache_dir)
    finally:
        tracer.close()
    if not grid.from_cache:
        GRIDS_BUILT += 1
    return grid


def _frame_task(scene, settings, grid, pixels=None):
    """One whole frame on a worker: its BVH and light trees built here, the
    shared visibility grid (or None) used when it belongs to this scene's
    forest, the tiles in this worker's one thread. (RenderResult, CPU s)."""
    import dataclasses
    from .render import Renderer
    cpu0 = time.process_time()
    settings = dataclasses.replace(settings, scheduler=None, threads=1, processes=False)
    renderer = Renderer(scene, threads=1, seed=settings.seed)
    try:
        if grid is not None and settings.visibility_grid and not settings.reference:
            from .visgrid import VisibilityGrid
            direct = renderer.light_setup(dataclasses.replace(settings, indirect=False))
            if grid.key == VisibilityGrid.cache_key(direct.scene, direct.forest):
                direct.visibility = grid
        result = renderer.render(settings, pixels=pixels)
    finally:
        renderer.close()
    result.stats.worker_cpu_seconds = time.process_time() - cpu0
    return result


# -- tiles of one frame ---------------------------------------------------------------

@dataclasses.dataclass
class ClusterStats:
    """A cluster render's figures: setup_bytes (the set-up scattered once),
    scatter_seconds (wall), cancel_seconds (wall, from the cancel to no
    tile of the render left running), workers_restarted (workers still
    running a cancelled tile after CANCEL_GRACE, stopped); for
    render_frames: frames (yielded), grids (visibility-grid tasks),
    cancelled."""

    setup_bytes: int = 0
    scatter_seconds: float = 0.0
    cancel_seconds: float = 0.0
    workers_restarted: int = 0
    setup_rescatters: int = 0
    frames: int = 0
    grids: int = 0
    cancelled: bool = False

    def add_cancel(self, other: "ClusterStats") -> None:
        """Take a cancel's figures (cancel_futures)."""
        self.cancel_seconds += other.cancel_seconds
        self.workers_restarted += other.workers_restarted


class ClusterPool:
    """Runs one render's tiles on a Dask cluster; the same interface as
    workers.WorkerPool (run). `stats` holds the last render's figures
    (ClusterStats: setup_bytes, scatter_seconds, cancel_seconds,
    workers_restarted)."""

    def __init__(self, client, scheduler: str = ""):
        self.client = client
        self.scheduler = scheduler
        self.stats = ClusterStats()

    @property
    def label(self) -> str:
        n = len(self.client.nthreads())
        return f"cluster {self.scheduler} ({n} worker{'s' if n != 1 else ''})"

    def run(self, setup, tasks, n_tiles: int, on_done, should_stop) -> list:
        """As workers.WorkerPool.run: tiles 0..n_tiles-1 in order of
        submission, on_done(i, result, cpu s, Embree cpu s, rays) in this
        thread as they finish, should_stop() polled after each finished tile
        and every POLL_SECONDS (True: every future cancelled); returns the
        tiles not done after a stop. ClusterError when a tile fails or the
        cluster has had no worker for NO_WORKERS_TIMEOUT seconds (the tiles
        not done in its `.unfinished`)."""
        distributed = _distributed()
        client = self.client
        done: set = set()
        pending: dict = {}     # future -> tile index
        prefix = f"lightcuts-tile-{uuid.uuid4().hex[:12]}-"
        t0 = time.perf_counter()

        def scatter():
            try:
                # One copy from the client; the workers replicate it among themselves.
                [future] = client.scatter([setup], broadcast=True, hash=False)
            except Exception as exc:
                raise ClusterError(f"the set-up could not be scattered to the cluster {self.scheduler}: "
                                   f"{type(exc).__name__}: {exc}") from exc
            return future

        setup_future = scatter()
        self.stats = ClusterStats(setup_bytes=int(setup.nbytes()), scatter_seconds=time.perf_counter() - t0)
        rescatters = 0
        setup_version: dict = {}   # future -> the scatter (0, 1, ...) its set-up came from

        def submit(i: int, attempt: int):
            key = prefix + str(i) + (f"-r{attempt}" if attempt else "")
            f = client.submit(_tile_task, setup_future.key, setup_future, tasks(i), key=key, pure=False)
            pending[f] = i
            setup_version[f] = attempt
            completed.add(f)
        completed = distributed.as_completed()
        next_tile = 0
        threads, threads_checked = 0, 0.0
        no_worker_since = None
        unfinished = lambda: [i for i in range(n_tiles) if i not in done]  # noqa: E731
        try:
            while True:
                now = time.monotonic()
                if now - threads_checked > 1.0:   # (workers come and go)
                    threads, threads_checked = sum(client.nthreads().values()), now
                    if threads:
                        no_worker_since = None
                    else:
                        no_worker_since = no_worker_since or now
                        if now - no_worker_since > NO_WORKERS_TIMEOUT:
                            raise ClusterError(f"the cluster {self.scheduler} has had no worker for "
                                               f"{NO_WORKERS_TIMEOUT:.0f} s")
                while next_tile < n_tiles and len(pending) < TILES_PER_THREAD * max(threads, 1):
                    submit(next_tile, rescatters)
                    next_tile += 1
                if not pending:
                    return []
                batch = completed.next_batch(block=False) if completed.has_ready() else []
                for f in batch:
                    i = pending.pop(f)
                    version = setup_version.pop(f)
                    try:
                        result, cpu, embree, rays = f.result()
                    except Exception as exc:
                        if _setup_lost(exc) and rescatters < SETUP_RESCATTERS:
                            # Every worker that held the set-up died before the
                            # others had copied it (Dask forgets the scattered
                            # data and cancels the tiles that need it): scatter
                            # it again and re-run the tile; the other tiles
                            # waiting on the lost copy come back here too.
                            if version == rescatters:
                                rescatters += 1
                                self.stats.setup_rescatters = rescatters
                                client.cancel([setup_future], force=True)
                                setup_future = scatter()
                            submit(i, rescatters)
                            continue
                        raise ClusterError(f"tile {i} failed on the cluster {self.scheduler}: "
                                           f"{type(exc).__name__}: {exc}") from exc
                    done.add(i)
                    on_done(i, result, cpu, embree, rays)
                    if should_stop():
                        break
                if should_stop():
                    self._cancel(list(pending), prefix)
                    pending.clear()
                    return unfinished()
                if not batch:
                    time.sleep(POLL_SECONDS / 2)
        except BaseException as exc:  # (Ctrl-C in the loop: the futures are cancelled too)
            self._cancel(list(pending), prefix)
            if isinstance(exc, ClusterError):
                exc.unfinished = unfinished()
            raise
        finally:
            try:
                client.cancel([setup_future], force=True)
                client.run(drop_worker_state)
            except Exception as exc:  # (the cluster gone meanwhile: nothing of the render lost)
                cleanup_failed(f"releasing the render's set-up on the cluster {self.scheduler}", exc)

    def _cancel(self, futures, prefix: str) -> None:
        self.stats.add_cancel(cancel_futures(self.client, futures, prefix))


def _setup_lost(exc: BaseException) -> bool:
    """True for the error of a tile whose scattered set-up Dask lost (every
    worker holding it died): Dask cancels the dependent tile ("already
    forgotten") or reports its input lost."""
    import concurrent.futures
    return (isinstance(exc, concurrent.futures.CancelledError)
            or type(exc).__name__ in ("FutureCancelledError", "CancelledError"))


def cancel_futures(client, futures, prefix: str) -> dict:
    """Cancel `futures` (keys starting with `prefix`); workers still running
    one of them CANCEL_GRACE seconds later are stopped (Dask cannot stop a
    running task; their nannies start them again), so none stays busy.
    Returns ClusterStats (cancel_seconds, workers_restarted)."""
    stats = ClusterStats()
    if not futures:
        return stats
    t0 = time.monotonic()
    try:
        client.cancel(futures, force=True)
        while True:
            running = client.run(_running_keys, on_error="ignore")
            busy = [w for w, keys in running.items()
                    if isinstance(keys, list) and any(k.startswith(prefix) for k in keys)]
            if not busy or time.monotonic() - t0 > CANCEL_GRACE:
                break
            time.sleep(POLL_SECONDS)
        if busy:
            client.run(_exit_worker, workers=busy, wait=False)
            stats.workers_restarted = len(busy)
    except Exception as exc:  # (a cluster gone meanwhile has nothing left to cancel)
        cleanup_failed("cancelling the render's tiles on the cluster", exc)
    stats.cancel_seconds = time.monotonic() - t0
    return stats


async def _exit_worker() -> None:
    """Stop this worker process now (client.run, in its event loop: its one
    thread may be busy): its nanny starts a new one."""
    os._exit(1)


def _running_keys(dask_worker) -> list:
    """The keys a worker is executing now, cancelled ones included (client.run)."""
    return [str(ts.key) for ts in dask_worker.state.executing]


def tile_pool(scheduler: str) -> ClusterPool:
    """A ClusterPool on the cluster of `scheduler` (connect)."""
    return ClusterPool(connect(scheduler), scheduler)


# -- whole frames ----------------------------------------------------------------

def grid_key(scene, seed: int) -> str:
    """The scene state a visibility grid depends on, hashed in the client:
    the triangles, every light array and the seed of the light trees (the
    camera is not part of it)."""
    from .cache import content_key
    names = ("tri_vertices", "omni_position", "omni_intensity", "omni_spot_axis", "omni_spot_cos_half",
             "omni_spot_blend", "oriented_position", "oriented_normal", "oriented_intensity",
             "directional_direction", "directional_irradiance")
    return content_key("lightcuts-cluster-grid", {n: getattr(scene, n) for n in names}, {"seed": int(seed)})


def render_frames(frames, settings, client=None, cancel=None, stats: ClusterStats | None = None):
    """Render an animation on the cluster, one task per frame.

    frames: iterable of (frame number, Scene) or (frame number, Scene,
    pixels: (Q,2) the render region's pixels or None), each exported by the caller
    (consumed lazily: FRAMES_PER_THREAD frames per worker thread in flight).
    settings: RenderSettings with settings.scheduler (or give `client`).
    Yields (frame number, RenderResult) in the order of `frames`. The
    visibility grid of each scene state (grid_key) is one task whose result
    stays on the cluster for every frame of that state. cancel(): polled
    every POLL_SECONDS; True cancels every future and ends the iteration.
    stats (a ClusterStats, optional) is filled with frames, grids,
    cancelled and the cancel's figures.
    ClusterError when a frame fails on the cluster."""
    distributed = _distributed()
    settings = settings.validate()
    client = client or connect(settings.scheduler)
    stats = stats if stats is not None else ClusterStats()
    stats.frames, stats.grids, stats.cancelled = 0, 0, False
    prefix = f"lightcuts-frame-{uuid.uuid4().hex[:12]}-"
    # (the adaptive grid, visgrid_frame.py, is built per frame for the cells
    # its view needs; frames share its cells through the cache folder)
    use_grid = (settings.visibility_grid and not getattr(settings, "visibility_grid_adaptive", False)
                and not settings.reference)
    frames = iter(frames)
    queued: list = []            # [(frame number, future, grid key)] in order
    grids: dict = {}             # grid key -> future
    users: dict = {}             # grid key -> frames queued that use it
    exhausted = False
    n = 0
    try:
        while True:
            threads = max(sum(client.nthreads().values()), 1)
            while not exhausted and len(queued) < FRAMES_PER_THREAD * threads:
                item = next(frames, None)
                if item is None:
                    exhausted = True
                    break
                number, scene, pixels = item if len(item) == 3 else (*item, None)
                scene.validate()
                [scene_future] = client.scatter([scene], hash=False)
                key = grid = None
                if use_grid:
                    key = grid_key(scene, settings.seed)
                    if key not in grids:
                        grids[key] = client.submit(_grid_task, scene_future, settings.seed,
                                                   settings.visibility_cache_dir, key=f"{prefix}grid-{key[:16]}",
                                                   pure=False)
                        stats.grids += 1
                    grid = grids[key]
                    users[key] = users.get(key, 0) + 1
                future = client.submit(_frame_task, scene_future, settings, grid, pixels, key=f"{prefix}{n}",
                                       pure=False)
                n += 1
                queued.append((number, future, key))
            if not queued:
                return
            number, future, key = queued[0]
            try:
                distributed.wait([future], timeout=POLL_SECONDS)
            except TimeoutError:
                pass
            if cancel is not None and cancel():
                stats.cancelled = True
                return
            if not future.done():
                continue
            queued.pop(0)
            try:
                result = future.result()
            except Exception as exc:
                raise ClusterError(f"frame {number} failed on the cluster: {type(exc).__name__}: {exc}") from exc
            if key is not None:
                users[key] -= 1
                if not users[key] and not any(k == key for _, _, k in queued):
                    del users[key]
                    grids.pop(key).release()   # (a later frame of this state submits it again)
            stats.frames += 1
            yield number, result
    finally:
        left = [f for _, f, _ in queued] + list(grids.values())
        if left:
            stats.add_cancel(cancel_futures(client, left, prefix))
