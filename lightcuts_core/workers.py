"""Tiles refined in worker processes: each worker has its own Python, so no
lock is shared between them.

Why processes: a tile's cut selection and shading are many numpy calls on
arrays of 10^3-10^5 elements, and numpy lets go of Python's lock (GIL) in
each one. Two threads then hand the lock to each other at almost every call,
which costs more than the call itself on arrays of a few thousand elements,
while two processes take one thread's CPU each; in threads only Embree's
calls, which hold no lock, run fully in parallel. The measurements and the
command that prints them: docs/PERFORMANCE.md, "Why worker processes"
(`python -m tools.bench.workers --numpy-loops`).

A pool of `size` workers lives as long as the Python that started it (the
add-on's Blender session, a benchmark run) and is reused by every render:
each worker is `python -m lightcuts_core.workers`, started with the parent's
interpreter (sys.executable) and import path. A render sends every worker
its WorkerSetup once (scene, light forest, visibility grid, the lower
bounds' shaft BVH, and the refiner the render chose, refiners.py; the
worker builds its own Embree BVH), then a TileTask per tile: a tile's
shading points in, its CutResult out, as pickles over the worker's
stdin and stdout; at the end the workers drop the set-up (an idle worker
holds no scene). The set-up is pickled once per render, its large arrays
in one block of shared memory (shared_arrays.py: every worker maps the
same pages read-only instead of holding a copy; SHARE_MEMORY False, or a
block that cannot be made, pickles them by value). The scene and light
forest of a Renderer are already views of the blocks it keeps
(scene_block.py): they are pickled as references into those, and the
render's own block holds only what the render made (VPLs, grid, shafts). A reader thread per
worker waits on its stdout, so the render loop waits on one queue for the
next finished tile and checks cancel in between.

Each reply also carries the worker's CPU seconds so far (time.process_time:
its start-up, imports and BVH builds included), its CPU seconds inside Embree
and its rays, so a render's statistics count the work done in the workers.

A worker that cannot start or dies, a set-up or tile that cannot be
pickled, or workers whose copies of the scene would not fit in memory
(check_memory) raise WorkerError; the render then finishes its remaining
tiles in threads and says so in its warnings. After Esc, tiles still
running CANCEL_GRACE seconds later are given up and their workers killed.
Any other exception during a render (an error in a progress callback,
KeyboardInterrupt) kills the pool's workers at once, so the next render
starts with a clean pool. Workers ignore SIGINT (Ctrl-C reaches the whole
process group; the parent stops them).
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import pickle
import queue
import subprocess
import sys
import threading
import time
import traceback

import numpy as np

START_TIMEOUT = 120.0   # seconds for a new worker to import numpy, embreex and the core
POLL_SECONDS = 0.1      # the render loop checks cancel at least this often
CANCEL_GRACE = 1.0      # after Esc, seconds the tiles in flight may take before their workers are stopped
TILES_PER_WORKER = 2    # in flight per worker: one running, one waiting in its pipe


# Memory a worker needs beside its copy of the set-up: Python, numpy and
# embreex, a tile's arrays; and Embree's BVH per triangle (the vertices are
# the set-up's, read in place: raytrace._shared_mesh).
WORKER_BASE_BYTES = 150 << 20
# (measured, the process's RSS after a Tracer and its first ray: 81 B for 1M
# random triangles, 69 B for the night city's 2.46M; 129 B and 116 B with
# embreex's copy of the vertices, when it was 160)
BVH_BYTES_PER_TRIANGLE = 100
MEMORY_SHARE = 0.5  # the workers may take at most this share of the available memory
SHARE_MEMORY = True  # the set-up's large arrays in shared memory (False: a copy per worker, by value)


class WorkerError(RuntimeError):
    """A worker process could not start, died, could not take a task, or
    the workers would not fit in memory."""


def available_memory() -> int | None:
    """Bytes of memory available to new processes (Linux: MemAvailable; else
    the free physical pages), or None where it cannot be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


@dataclasses.dataclass
class WorkerSetup:
    """What every tile of one render is refined with, in the render's threads
    and in every worker: the scene (with its VPLs), its light forest, the
    visibility grid and the FullVisibility helper of the lower bounds (None
    when off), the shadow rays' offset scale and the refiner (refiners.py:
    the cut strategy, chosen once by the render from its settings; None
    only in set-ups that never shade). Built once per render
    (Renderer.render) and sent once to each worker (WorkerPool.run)."""

    scene: object
    forest: object
    visibility: object = None
    full_visibility: object = None
    offset_scale: float = 0.0
    refiner: object = None
    # (T,3) uint32 Embree's corner indices 3t + c (raytrace.corner_indices),
    # put in by pickle_setup when the set-up goes through shared memory: the
    # workers' tracers read the block's one copy instead of one each
    tri_corners: object = None

    def nbytes(self) -> int:
        """Bytes of the arrays one copy holds (the parts' array fields)."""
        parts = (self.scene, self.forest, self.visibility, self.full_visibility)
        return sum(a.nbytes for part in parts if part is not None and hasattr(part, "__dict__")
                   for a in vars(part).values() if hasattr(a, "nbytes"))


@dataclasses.dataclass
class TileTask:
    """One tile's work: its shading points (ShadingPoints, P) and their
    pixels xy (P,2) int ((-1, -1) for points reached through specular
    paths), sample (P,) int or None their samples (render.py; with them a
    secondary point refines against its pixel, pixel_threshold.py). Sent
    per tile."""

    points: object
    xy: np.ndarray
    sample: np.ndarray | None = None


def check_memory(size: int, setup: WorkerSetup, shared: bool | None = None) -> None:
    """WorkerError when `size` workers, each with a BVH of the triangles and
    either one shared copy of `setup` between them (shared, default
    SHARE_MEMORY) or a copy each, would take more than MEMORY_SHARE of the
    available memory (threads share the parent's copy)."""
    shared = SHARE_MEMORY if shared is None else shared
    copy = setup.nbytes()
    n_triangles = setup.scene.tri_vertices.shape[0]
    need = (size * (WORKER_BASE_BYTES + BVH_BYTES_PER_TRIANGLE * n_triangles)
            + copy * (1 if shared else size))
    free = available_memory()
    if free is not None and need > MEMORY_SHARE * free:
        raise WorkerError(f"{size} worker processes would need about {need / 2**30:.1f} GiB for their copies "
                          f"of the scene, more than half of the {free / 2**30:.1f} GiB available")


def shade_tile(setup: WorkerSetup, tracer, task: TileTask):
    """The CutResult of one tile: the set-up's refiner on the task's points
    (refiners.py). The same function runs in the render's threads, in the
    worker processes and on a cluster's workers."""
    return setup.refiner.shade(task.points, task.xy, setup, tracer, task.sample)


def shade_tile_counted(setup: WorkerSetup, tracer, task: TileTask):
    """shade_tile on a worker's copy of the set-up (a worker process or a
    cluster's worker): the CutResult's shafts_tested / shafts_empty are
    this tile's, not the copy's running counts since the set-up came."""
    full_visibility = setup.full_visibility
    if full_visibility is None:
        return shade_tile(setup, tracer, task)
    shafts0 = (full_visibility.shafts_tested, full_visibility.shafts_empty)
    result = shade_tile(setup, tracer, task)
    result.stats.shafts_tested = full_visibility.shafts_tested - shafts0[0]
    result.stats.shafts_empty = full_visibility.shafts_empty - shafts0[1]
    return result


def pickle_setup(setup: WorkerSetup, shared: bool | None = None, notes: list | None = None):
    """(message, SharedPickle or None): the set-up message for every worker,
    pickled once, its large arrays in a shared block when `shared` (default
    SHARE_MEMORY) and the block can be made, else by value. The caller
    closes the SharedPickle after the render. WorkerError when the set-up
    cannot be pickled. notes: receives the warning when the shared block
    could not be made (the set-up then goes by value, a copy per worker)."""
    from . import shared_arrays
    shared = SHARE_MEMORY if shared is None else shared
    try:
        if shared:
            try:
                if setup.tri_corners is None and getattr(setup.scene, "tri_vertices", None) is not None:
                    from .raytrace import corner_indices   # (the parent's tracer's array while it lives)
                    setup = dataclasses.replace(setup, tri_corners=corner_indices(setup.scene.tri_vertices.shape[0]))
                packed = shared_arrays.SharedPickle(setup)
                return ("setup", packed.payload), packed
            except Exception as exc:   # noqa: BLE001
                # No room in /dev/shm, no shared memory here, a resource
                # tracker that cannot start (an embedding application):
                # a copy per worker, said. (A set-up that cannot be pickled
                # fails again below, as a WorkerError.)
                if notes is not None:
                    notes.append("The worker processes received a copy of the scene each, not one in shared "
                                 f"memory: {type(exc).__name__}: {exc}")
        return ("setup", pickle.dumps(setup, protocol=pickle.HIGHEST_PROTOCOL)), None
    except (pickle.PicklingError, TypeError, AttributeError) as exc:
        raise WorkerError(f"the setup cannot be sent to a worker process: {exc}") from exc


def setup_array_bytes(setup: WorkerSetup) -> tuple:
    """(bytes in shared memory, bytes private) of the arrays the set-up's
    parts hold (their fields, and the arrays in their dicts, lists and
    nested records, each array counted once): in a worker, the views of the
    shared block against private copies (shared_arrays.shared_bytes)."""
    from .shared_arrays import shared_bytes
    seen: set = set()
    totals = [0, 0]

    def walk(obj, depth):
        if id(obj) in seen or depth > 4:
            return
        seen.add(id(obj))
        if isinstance(obj, np.ndarray):
            s = shared_bytes(obj)
            totals[0] += s
            totals[1] += int(obj.nbytes) - s
        elif isinstance(obj, dict):
            for v in obj.values():
                walk(v, depth + 1)
        elif isinstance(obj, (list, tuple)):
            for v in obj:
                walk(v, depth + 1)
        elif hasattr(obj, "__dict__") and not isinstance(obj, type):
            for v in vars(obj).values():
                walk(v, depth + 1)

    for part in (setup.scene, setup.forest, setup.visibility, setup.full_visibility):
        if part is not None:
            walk(part, 0)
    return totals[0], totals[1]


def own_memory() -> dict:
    """This process's memory in bytes from /proc/self/smaps_rollup (Linux):
    rss, pss (a page shared by k processes counts 1/k), private (its pages
    no other process maps); {} where it cannot be read."""
    keys = {"Rss": "rss", "Pss": "pss", "Private_Clean": "private", "Private_Dirty": "private"}
    out: dict = {}
    try:
        with open("/proc/self/smaps_rollup") as f:
            for line in f:
                key, _, rest = line.partition(":")
                if key in keys:
                    out[keys[key]] = out.get(keys[key], 0) + int(rest.split()[0]) * 1024
    except (OSError, ValueError, IndexError):
        return {}
    return out


def worker_command() -> list:
    """The command line of a worker, or WorkerError when this Python cannot
    start one (sys.executable is not a Python interpreter, e.g. an embedding
    application that does not set it)."""
    exe = sys.executable or ""
    if not exe or not os.path.basename(exe).lower().startswith("python"):
        raise WorkerError(f"no Python interpreter to start worker processes with (sys.executable = {exe!r})")
    return [exe, "-m", "lightcuts_core.workers"]


def _worker_env() -> dict:
    env = dict(os.environ)
    # The parent's copy of the core first, then the parent's import path
    # (an installed extension's wheels).
    core_dir = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    paths = [core_dir] + [p for p in sys.path if p and os.path.abspath(p) != core_dir]
    env["PYTHONPATH"] = os.pathsep.join(paths)
    # One thread per worker: BLAS's own threads spin on the render's cores.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    return env


class _Worker:
    """One worker process, its pipes and the thread that reads its replies
    into the pool's event queue as (worker index, message)."""

    def __init__(self, index: int, events: "queue.Queue"):
        self.index = index
        self.in_flight: set = set()
        self.cpu_seen = 0.0      # its cumulative CPU and Embree CPU at its last reply
        self.embree_seen = 0.0
        self.rays_seen = 0
        try:
            self.proc = subprocess.Popen(worker_command(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         env=_worker_env(),
                                         # (Windows: no console window per worker)
                                         creationflags=getattr(subprocess, "CREATE_NO_WINDOW", 0))
        except OSError as exc:
            raise WorkerError(f"could not start a worker process: {exc}") from exc
        self._reader = threading.Thread(target=self._read, args=(events,), daemon=True,
                                        name=f"lightcuts-worker-{index}")
        self._reader.start()

    def _read(self, events):
        out = self.proc.stdout
        try:
            while True:
                events.put((self.index, pickle.load(out)))
        except Exception:  # EOF: the worker exited or died
            events.put((self.index, ("died", None)))
        finally:
            out.close()

    def send(self, message) -> None:
        try:
            pickle.dump(message, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.proc.stdin.flush()
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            raise WorkerError(f"the {message[0]} cannot be sent to a worker process: {exc}") from exc
        except (OSError, ValueError) as exc:
            raise WorkerError(f"worker process {self.index} does not take tasks "
                              f"(exit code {self.proc.poll()})") from exc

    def alive(self) -> bool:
        return self.proc.poll() is None

    def close(self, timeout: float = 2.0) -> None:
        """Ask the worker to exit; killed after `timeout` seconds (0: now)."""
        if timeout > 0:
            try:
                self.send(("exit",))
                self.proc.stdin.close()
            except (WorkerError, OSError, ValueError):
                pass
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        try:
            self.proc.stdin.close()
        except OSError:
            pass


class WorkerPool:
    """`size` worker processes, started and checked ready (WorkerError if
    not within START_TIMEOUT)."""

    def __init__(self, size: int):
        self.size = int(size)
        self.events: queue.Queue = queue.Queue()
        self.workers: list = []
        self._busy = threading.Lock()  # one render's tiles at a time (renders in threads wait)
        self.notes: list = []          # the last render's warnings (pickle_setup)
        try:
            self.workers = [_Worker(i, self.events) for i in range(self.size)]
            ready = set()
            deadline = time.monotonic() + START_TIMEOUT
            while len(ready) < self.size:
                index, message = self._next(deadline - time.monotonic())
                if message[0] != "ready":
                    raise WorkerError(f"worker process {index} failed to start "
                                      f"(exit code {self.workers[index].proc.poll()}; its error is on stderr)")
                ready.add(index)
        except BaseException:
            self.close()
            raise

    def _next(self, timeout: float):
        try:
            return self.events.get(timeout=max(timeout, 0.0))
        except queue.Empty:
            raise WorkerError(f"worker processes did not answer within {START_TIMEOUT:.0f} s") from None

    def alive(self) -> bool:
        return all(w.alive() for w in self.workers)

    def close(self, timeout: float = 2.0) -> None:
        for w in self.workers:
            w.close(timeout)
        self.workers = []

    def probe(self, setup: WorkerSetup) -> list:
        """Send `setup` to every worker and ask each what it holds: per
        worker (pid, bytes of the set-up's arrays in shared memory, bytes
        private (setup_array_bytes), its memory then (own_memory: rss, pss,
        private)), after it built its BVH; then the workers drop it. For
        tests and benchmarks (no tile is refined)."""
        with self._busy:
            message, packed = pickle_setup(setup)
            try:
                for w in self.workers:
                    w.send(message)
                    w.send(("probe",))
                replies = {}
                deadline = time.monotonic() + START_TIMEOUT
                while len(replies) < len(self.workers):
                    index, reply = self._next(deadline - time.monotonic())
                    if reply[0] != "probe":
                        raise WorkerError(f"worker process {index} answered {reply[0]!r} to a probe")
                    replies[index] = reply[1:]
                for w in self.workers:
                    w.send(("drop",))
                return [replies[i] for i in range(len(self.workers))]
            finally:
                if packed is not None:
                    packed.close()

    def run(self, setup, tasks, n_tiles: int, on_done, should_stop) -> list:
        """Refine tiles 0..n_tiles-1 in the workers, in order of submission.

        setup: the WorkerSetup, sent to every
        worker first and dropped by them at the end (an idle worker holds
        no scene). tasks(i): the TileTask of tile i.
        on_done(i, result, cpu_seconds, embree_cpu_seconds, rays): called in
        this thread as tiles finish, with the worker's CPU, Embree CPU and
        rays since its last reply. should_stop(): polled after each finished
        tile and every POLL_SECONDS; True stops submitting (Esc), and the
        tiles running then may finish within CANCEL_GRACE seconds, else
        their workers are stopped. Returns the tiles not done after a stop. Raises WorkerError if a worker fails; the tiles not
        done are then in its `.unfinished`."""
        with self._busy:
            return self._run(setup, tasks, n_tiles, on_done, should_stop)

    def _run(self, setup, tasks, n_tiles, on_done, should_stop):
        next_tile = 0
        done = set()
        stopped, stop_time = False, 0.0
        packed = None
        try:
            # (pickled once; its large arrays in one shared block, which every
            # worker maps: no copy per worker)
            self.notes = []     # (this render's warnings: read by the render after run)
            message, packed = pickle_setup(setup, notes=self.notes)
            for w in self.workers:
                w.send(message)
            del message
            while True:
                if not stopped:
                    # (the last tiles one per worker: a tile waiting behind a
                    # running one could not go to a worker that is idle)
                    tail = n_tiles - next_tile <= len(self.workers) * TILES_PER_WORKER
                    limit = 1 if tail else TILES_PER_WORKER
                    for w in self.workers:
                        while next_tile < n_tiles and len(w.in_flight) < limit:
                            w.send(("tile", next_tile, tasks(next_tile)))
                            w.in_flight.add(next_tile)
                            next_tile += 1
                if not any(w.in_flight for w in self.workers):
                    break
                if stopped and time.monotonic() > stop_time + CANCEL_GRACE:
                    # Esc: the tiles still running are given up and their
                    # workers stopped (a thread could not be); the next
                    # render starts new ones.
                    _discard(self, timeout=0)
                    return [i for i in range(n_tiles) if i not in done]
                try:
                    index, message = self.events.get(timeout=POLL_SECONDS)
                except queue.Empty:
                    if not stopped and should_stop():
                        stopped, stop_time = True, time.monotonic()
                    continue
                w = self.workers[index]
                if message[0] == "done":
                    _, i, result, cpu, embree, rays = message
                    w.in_flight.discard(i)
                    done.add(i)
                    on_done(i, result, cpu - w.cpu_seen, embree - w.embree_seen, rays - w.rays_seen)
                    w.cpu_seen, w.embree_seen, w.rays_seen = cpu, embree, rays
                    if not stopped and should_stop():
                        stopped, stop_time = True, time.monotonic()
                elif message[0] == "error":
                    _, i, text = message
                    w.in_flight.discard(i)
                    raise WorkerError(f"tile {i} failed in worker process {index}:\n{text}")
                else:  # "died"
                    raise WorkerError(f"worker process {index} exited (code {w.proc.wait()}) "
                                      f"while refining tiles {sorted(w.in_flight)}")
            for w in self.workers:
                w.send(("drop",))
        except WorkerError as exc:
            exc.unfinished = [i for i in range(n_tiles) if i not in done]
            _discard(self)
            raise
        except BaseException:
            # Anything else (an error in on_done or tasks, KeyboardInterrupt):
            # the workers may still hold tiles and their replies would reach
            # the next render. Stop them now; the next render starts new ones.
            _discard(self, timeout=0)
            raise
        finally:
            if packed is not None:   # (the workers keep their mappings until they drop the set-up)
                packed.close()
        return [i for i in range(next_tile, n_tiles)]


_POOL: WorkerPool | None = None
_POOL_LOCK = threading.Lock()


def shared_pool(size: int) -> WorkerPool:
    """The process's pool of `size` workers, started at the first call and
    reused by later renders (restarted when the size changes or a worker
    died). Raises WorkerError when workers cannot be started."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is not None and (_POOL.size != size or not _POOL.alive()):
            _POOL.close()
            _POOL = None
        if _POOL is None:
            _POOL = WorkerPool(size)
        return _POOL


def _discard(pool: WorkerPool, timeout: float = 2.0) -> None:
    """Close a pool that failed or was stopped (the next render starts a
    new one); timeout 0: kill its workers now."""
    global _POOL
    pool.close(timeout)
    with _POOL_LOCK:
        if _POOL is pool:
            _POOL = None


def close_shared_pool() -> None:
    global _POOL
    with _POOL_LOCK:
        if _POOL is not None:
            _POOL.close()
            _POOL = None


atexit.register(close_shared_pool)


# -- the worker's side ------------------------------------------------------

def _serve(inp, out) -> None:
    """Answer the parent's messages until it says exit or closes the pipe:
    ("setup", WorkerSetup or its pickle: pickle_setup), ("tile", i, TileTask)
    -> ("done", i, CutResult, cpu s, Embree cpu s, rays) or
    ("error", i, traceback text), ("probe",) -> ("probe", pid, shared
    bytes, private bytes of the set-up held (setup_array_bytes), the
    worker's own_memory() with its BVH built),
    ("drop",): forget the set-up (and unmap its shared block)."""
    from .raytrace import Tracer
    from . import shared_arrays

    def reply(message):
        pickle.dump(message, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()

    reply(("ready", os.getpid()))
    state = None
    earlier = [0.0, 0]  # Embree CPU and rays of the tracers of earlier set-ups
    while True:
        try:
            message = pickle.load(inp)
        except EOFError:
            return
        if message[0] == "exit":
            return
        if message[0] in ("setup", "drop"):
            if state is not None:
                earlier[0] += state[0].cpu_seconds
                earlier[1] += state[0].rays_traced
                state[0].close()
                state = None
                shared_arrays.release()   # (nothing views the block any more)
            if message[0] == "setup":
                state = _load_setup(message[1], Tracer)
            message = None
            continue
        if message[0] == "probe":
            shared, private = setup_array_bytes(state[1]) if state is not None else (0, 0)
            if state is not None:   # (one ray: Embree builds its BVH at the first query; not counted)
                tracer = state[0]
                counts = (tracer.rays_traced, tracer.cpu_seconds)
                tracer.intersect(np.zeros((1, 3), np.float32), np.float32([[0.0, 0.0, 1.0]]))
                tracer.rays_traced, tracer.cpu_seconds = counts
                tracer = None
            reply(("probe", os.getpid(), shared, private, own_memory()))
            continue
        reply(_tile_reply(state, message[1], message[2], earlier))
        message = None


def _load_setup(setup, tracer_type) -> tuple:
    """(Tracer, WorkerSetup) of a set-up message's payload (its pickle, or
    the WorkerSetup itself)."""
    from . import shared_arrays
    if isinstance(setup, bytes):
        setup = shared_arrays.loads(setup)
    cells = getattr(setup.full_visibility, "cells", None)
    if cells is not None:   # (the copy is dropped with the set-up: its new proofs go back per tile)
        cells.record = True
    return tracer_type(setup.scene.tri_vertices, threads=1, corners=setup.tri_corners), setup


def _tile_reply(state, i: int, task: TileTask, earlier) -> tuple:
    """The reply to tile i: ("done", i, CutResult, cpu s, Embree cpu s,
    rays) or ("error", i, traceback text). (A function of its own: no
    local keeps the set-up alive after a drop.)"""
    try:
        if state is None:
            raise RuntimeError("a tile before any set-up")
        tracer, setup = state
        result = shade_tile_counted(setup, tracer, task)
        cells = getattr(setup.full_visibility, "cells", None)
        if cells is not None:   # (its new proofs, for the parent's cache)
            result.shaft_proofs = cells.take_new()
    except Exception:
        return ("error", i, traceback.format_exc())
    return ("done", i, result, time.process_time(), earlier[0] + tracer.cpu_seconds,
            earlier[1] + tracer.rays_traced)


def main() -> None:
    # Ctrl-C in a terminal reaches the whole process group: the parent
    # decides (it stops the render and its workers), a worker prints nothing.
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The replies go to the original stdout; anything printed (by Python or
    # by C code) goes to stderr, never into the pipe.
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    _serve(sys.stdin.buffer, out)


if __name__ == "__main__":
    main()
