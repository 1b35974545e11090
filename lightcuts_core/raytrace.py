"""Visibility through Embree (embreex): closest hits for camera rays and
occlusion for shadow rays, in large batches.

One ``EmbreeScene.run`` call traces on one core and releases the GIL, so a
batch is split over a pool of threads.

The triangles reach Embree as shared buffers (``_shared_mesh``): Embree
reads the scene's (T,3,3) float32 vertices where they lie (in a worker
process, the set-up's block of shared memory: one copy for every
process) instead of embreex's ``TriangleMesh`` copy, 60 B per triangle
(16-byte vertices and corner indices) filled element by element (~10 s per
million triangles); the BVH and its hits are the same (the same vertex
values; docs/PERFORMANCE.md, "Memory and scale"). Their corner indices
(T,3) uint32 3t + c are the same for every process: one array per process
(``corner_indices``), and a worker's tracer reads the parent's from the
set-up's shared block (workers.WorkerSetup.tri_corners).
"""

from __future__ import annotations

import ctypes
import dataclasses
import glob
import mmap
import os
import threading
import time
import weakref
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import embreex
from embreex import rtcore as rtc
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


# Embree reads the scene's vertices in place (False: embreex's copy, as
# before; benchmarks compare the two).
SHARED_VERTICES = True

# Embree 4's C API (embree4/rtcore_common.h, rtcore_buffer.h, rtcore_geometry.h)
_RTC_GEOMETRY_TYPE_TRIANGLE = 0
_RTC_BUFFER_TYPE_INDEX, _RTC_BUFFER_TYPE_VERTEX = 0, 1
_RTC_FORMAT_UINT3, _RTC_FORMAT_FLOAT3 = 0x5003, 0x9003

_EMBREE_LIB = None   # ctypes.CDLL of embreex's libembree4, False where it cannot be used


def _embree_library():
    """The Embree 4 library embreex's modules are linked against (its wheel's
    embreex.libs, or the system's libembree4), with the few entry points
    _shared_mesh calls declared; None when not found."""
    global _EMBREE_LIB
    if _EMBREE_LIB is None:
        _EMBREE_LIB = False
        here = os.path.dirname(os.path.dirname(os.path.abspath(embreex.__file__)))
        for path in sorted(glob.glob(os.path.join(here, "embreex.libs", "libembree4*.so*"))) + ["libembree4.so.4"]:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            vp, u, sz = ctypes.c_void_p, ctypes.c_uint, ctypes.c_size_t
            for name, res, args in (("rtcNewGeometry", vp, (vp, ctypes.c_int)),
                                    ("rtcSetSharedGeometryBuffer", None, (vp, ctypes.c_int, u, ctypes.c_int, vp,
                                                                          sz, sz, sz)),
                                    ("rtcCommitGeometry", None, (vp,)), ("rtcAttachGeometry", u, (vp, vp)),
                                    ("rtcReleaseGeometry", None, (vp,)), ("rtcGetSceneDevice", vp, (vp,)),
                                    ("rtcReleaseDevice", None, (vp,)), ("rtcGetDeviceError", ctypes.c_int, (vp,))):
                fn = getattr(lib, name)
                fn.restype, fn.argtypes = res, list(args)
            _EMBREE_LIB = lib
            break
    return _EMBREE_LIB or None


def _handles(scene, device):
    """(RTCScene, RTCDevice) pointers of an embreex EmbreeScene created on
    ``device`` (an embreex EmbreeDevice), or None. They are cdef fields of
    the Cython objects, read at their offsets after PyObject's header
    (EmbreeScene: scene_i, is_committed, device; EmbreeDevice: device), and
    trusted only when the scene's device field is this very device object,
    it is not committed yet and Embree says the scene belongs to that
    device."""
    head = ctypes.sizeof(ctypes.c_ssize_t) + ctypes.sizeof(ctypes.c_void_p)   # (ob_refcnt, ob_type)
    ptr = ctypes.sizeof(ctypes.c_void_p)
    if (ctypes.c_void_p.from_address(id(scene) + head + 2 * ptr).value != id(device)
            or ctypes.c_int.from_address(id(scene) + head + ptr).value != 0):
        return None
    scene_h = ctypes.c_void_p.from_address(id(scene) + head).value
    device_h = ctypes.c_void_p.from_address(id(device) + head).value
    lib = _embree_library()
    if not scene_h or not device_h or lib is None:
        return None
    owner = lib.rtcGetSceneDevice(scene_h)    # (one more reference to the device: released)
    if owner:
        lib.rtcReleaseDevice(owner)
    return (scene_h, device_h) if owner == device_h else None


def _readable_vertices(tri_vertices: np.ndarray) -> np.ndarray:
    """(T*3*3 [+4],) float32 of (T,3,3) float32 C-contiguous vertices that
    Embree may read with 16-byte loads: Embree's float3 vertex buffers must
    stay readable 4 bytes past their last vertex, which holds when the
    array does not end on a page boundary (the last page is mapped);
    otherwise a copy with 4 bytes more."""
    flat = tri_vertices.reshape(-1)
    if (flat.ctypes.data + flat.nbytes) % mmap.PAGESIZE:
        return flat
    padded = np.zeros(flat.size + 4, np.float32)
    padded[:flat.size] = flat
    return padded


_CORNERS = weakref.WeakValueDictionary()   # T -> the (T,3) corner indices some tracer holds


def corner_indices(n_triangles: int) -> np.ndarray:
    """(T,3) uint32 read-only corner indices 3t + c of T triangles' (T,3,3)
    vertices (Embree's index buffer): one array for every tracer of this
    process that holds it (12 B per triangle, 28 MiB for the night city)."""
    n = int(n_triangles)
    corners = _CORNERS.get(n)
    if corners is None:
        corners = np.arange(3 * n, dtype=np.uint32).reshape(-1, 3)   # (T,3) corner c of t: 3t + c
        corners.flags.writeable = False
        _CORNERS[n] = corners
    return corners


def _usable_corners(corners, n_triangles: int) -> bool:
    """Whether given corner indices can be Embree's index buffer of T
    triangles: (T,3) uint32 C-contiguous, 3t + c at the first and last
    triangle (made by corner_indices; a worker's, from the set-up)."""
    return (isinstance(corners, np.ndarray) and corners.shape == (n_triangles, 3) and corners.dtype == np.uint32
            and corners.flags.c_contiguous and n_triangles > 0 and corners[0].tolist() == [0, 1, 2]
            and corners[-1].tolist() == [3 * n_triangles - 3, 3 * n_triangles - 2, 3 * n_triangles - 1])


def _shared_mesh(scene, device, tri_vertices: np.ndarray, corners=None):
    """Attach the triangles (T,3,3) float32 C-contiguous to the embreex
    scene (not yet committed) as one Embree triangle geometry over shared
    buffers: the vertices read in place, corner indices (T,3) uint32
    3t + j (`corners` when usable, e.g. a view of the set-up's shared
    block in a worker; else corner_indices). Returns what Embree reads
    (kept for the scene's life: the vertices' array and the indices), or
    None when the library or the handles cannot be had (the caller builds
    embreex's TriangleMesh)."""
    handles = _handles(scene, device) if tri_vertices.shape[0] else None
    if handles is None:
        return None
    scene_h, device_h = handles
    lib = _embree_library()
    vertices = _readable_vertices(tri_vertices)
    if not _usable_corners(corners, tri_vertices.shape[0]):
        corners = corner_indices(tri_vertices.shape[0])
    geom = lib.rtcNewGeometry(device_h, _RTC_GEOMETRY_TYPE_TRIANGLE)
    if not geom:
        return None
    lib.rtcSetSharedGeometryBuffer(geom, _RTC_BUFFER_TYPE_VERTEX, 0, _RTC_FORMAT_FLOAT3, vertices.ctypes.data,
                                   0, 12, 3 * tri_vertices.shape[0])
    lib.rtcSetSharedGeometryBuffer(geom, _RTC_BUFFER_TYPE_INDEX, 0, _RTC_FORMAT_UINT3, corners.ctypes.data,
                                   0, 12, tri_vertices.shape[0])
    lib.rtcCommitGeometry(geom)
    geom_id = lib.rtcAttachGeometry(scene_h, geom)
    lib.rtcReleaseGeometry(geom)
    error = lib.rtcGetDeviceError(device_h)
    if error or geom_id != 0:
        raise RuntimeError(f"Embree could not take the scene's {tri_vertices.shape[0]} triangles "
                           f"(error {error}, geometry {geom_id})")
    return vertices, corners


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

    def __init__(self, tri_vertices: np.ndarray, threads: int | None = None, robust: bool = True,
                 corners: np.ndarray | None = None):
        """corners: the (T,3) uint32 corner indices to hand Embree (a view
        of the set-up's shared block in a worker; None: corner_indices)."""
        device = rtc.EmbreeDevice()
        self._scene = rtcs.EmbreeScene(device, robust=robust)
        self.tri_vertices = np.ascontiguousarray(tri_vertices, np.float32)  # (lightsets.subset_tracer)
        # (Embree reads these buffers for the scene's life; embreex's mesh: its copy)
        self._mesh = _shared_mesh(self._scene, device, self.tri_vertices, corners) if SHARED_VERTICES else None
        if self._mesh is None:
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
        except (AttributeError, TypeError):  # (interpreter teardown: attributes or globals gone)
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
