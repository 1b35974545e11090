"""Visibility through Embree (embreex): closest hits for camera rays and
occlusion for shadow rays, in large batches.

One ``EmbreeScene.run`` call traces on one core and releases the GIL, so a
batch is split over a pool of threads.
"""

from __future__ import annotations

import dataclasses
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

# Below this many rays a batch is traced on the calling thread.
_MIN_RAYS_PER_THREAD = 32768


def _ray_rows(a) -> np.ndarray:
    """(R,3) float32 rays' origins or directions for Embree: a float32 (R,3)
    view of wider rows (e.g. the first 3 columns of (R,4) rows) is passed as
    is, since embreex reads its arrays through their strides; anything else
    is converted to a contiguous float32 array."""
    if (isinstance(a, np.ndarray) and a.dtype == np.float32 and a.ndim == 2 and a.shape[1] == 3
            and a.strides[1] == 4):
        return a
    return np.ascontiguousarray(a, np.float32)


def default_threads() -> int:
    """Usable cores (respects CPU affinity)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclasses.dataclass
class Hits:
    """Closest hits of R camera rays.

    tri (R,) int32: hit triangle, -1 for a miss; t (R,) float32 distance;
    u, v (R,) float32 barycentrics of corners 1 and 2.
    """

    tri: np.ndarray
    t: np.ndarray
    u: np.ndarray
    v: np.ndarray


class Tracer:
    """Embree scene over the triangles of a Scene (T,3,3 float32)."""

    def __init__(self, tri_vertices: np.ndarray, threads: int | None = None, robust: bool = True):
        self._scene = rtcs.EmbreeScene(robust=robust)
        self.tri_vertices = np.ascontiguousarray(tri_vertices, np.float32)  # (lightsets.subset_tracer)
        self._mesh = TriangleMesh(self._scene, self.tri_vertices)
        self.threads = threads or default_threads()
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self.rays_traced = 0
        # CPU seconds of the calling threads inside Embree's run calls
        # (time.thread_time, summed over threads): what the rays cost, free
        # of waits for Python's lock and of other processes on the machine.
        self.cpu_seconds = 0.0
        self._cpu_lock = threading.Lock()

    def _embree(self, *args, **kwargs):
        """self._scene.run(...), its thread CPU time added to cpu_seconds."""
        t0 = time.thread_time()
        res = self._scene.run(*args, **kwargs)
        dt = time.thread_time() - t0
        with self._cpu_lock:
            self.cpu_seconds += dt
        return res

    def count_remote(self, rays: int, cpu_seconds: float) -> None:
        """Count the rays and Embree CPU seconds of a worker process's tracer
        that traced for this one (render.Renderer with worker processes)."""
        with self._cpu_lock:
            self.rays_traced += int(rays)
            self.cpu_seconds += float(cpu_seconds)

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=False)
            self._pool = None

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    # -- batching -----------------------------------------------------------
    def _split(self, n: int, threads: int | None):
        threads = self.threads if threads is None else threads
        parts = min(threads, max(1, n // _MIN_RAYS_PER_THREAD))
        if parts <= 1 or self._pool is None:
            return None
        return np.linspace(0, n, parts + 1).astype(np.int64)

    def _run(self, fn, n, threads):
        edges = self._split(n, threads)
        if edges is None:
            fn(0, n)
            return
        futures = [self._pool.submit(fn, int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
        for f in futures:
            f.result()

    # -- queries ------------------------------------------------------------
    def intersect(self, origin: np.ndarray, direction: np.ndarray, threads: int | None = None) -> Hits:
        """Closest hit of rays origin (R,3), direction (R,3) (need not be unit)."""
        origin = np.ascontiguousarray(origin, np.float32)
        direction = np.ascontiguousarray(direction, np.float32)
        n = origin.shape[0]
        tri = np.empty(n, np.int32)
        t = np.empty(n, np.float32)
        u = np.empty(n, np.float32)
        v = np.empty(n, np.float32)

        def work(a, b):
            res = self._embree(origin[a:b], direction[a:b], output=1)
            tri[a:b] = res["primID"]
            t[a:b] = res["tfar"]
            u[a:b] = res["u"]
            v[a:b] = res["v"]

        if n:
            self._run(work, n, threads)
        self.rays_traced += n
        return Hits(tri, t, u, v)

    def occluded(self, origin: np.ndarray, direction: np.ndarray, tfar: np.ndarray,
                 threads: int | None = None) -> np.ndarray:
        """Shadow rays: (R,) bool, True where something lies within (0, tfar)."""
        origin = _ray_rows(origin)
        direction = _ray_rows(direction)
        tfar = np.ascontiguousarray(tfar, np.float32)
        n = origin.shape[0]
        blocked = np.empty(n, bool)

        def work(a, b):
            # embreex: 0 where blocked, -1 where clear.
            res = self._embree(origin[a:b], direction[a:b], dists=tfar[a:b], query="OCCLUDED")
            blocked[a:b] = res == 0

        if n:
            self._run(work, n, threads)
        self.rays_traced += n
        return blocked
