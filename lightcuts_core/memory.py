"""Memory a render needs, checked before it is allocated.

Embree does not report an allocation that fails (embreex does not check the
device's error): under an address-space limit (``ulimit -v``) or with too
little memory the process dies inside Embree's scene build, which in
Blender loses the user's unsaved work. So the render estimates what it is
about to allocate and refuses with ``NotEnoughMemory`` (a MemoryError with a
clear message) when that is more than what is left:

- the BVH: ``BVH_BYTES_PER_TRIANGLE`` per triangle (workers.py, measured as
  the process's RSS after a Tracer), plus, against an address-space limit,
  Embree's reservations: ``EMBREE_BASE_BYTES`` + ``EMBREE_BYTES_PER_THREAD``
  per thread (measured: the virtual size grew by 344 MB for 2 threads after
  the first rays, 2k to 2M triangles);
- the per-pixel buffers: ``SAMPLE_BYTES`` per camera sample (the frame's
  shading points and camera paths, the images, and the camera rays' batch
  of temporaries; measured 401 B per sample at 1920x1080 and 1 sample per
  pixel, 336 B at 4: ``python -m tools.bench.city --buffers``; 765 B and
  717 B before the camera rays were traced in batches of tiles; 367 B at
  1 sample since the pre-passes read the frame in batches, 386 B in the
  same run before; 133 B since a frame of more than one batch spools its
  shading points and per-sample arrays to a temporary folder,
  point_spool.py, 359 B in the same run before: the images, the pixels'
  and points' indices and a tile's reads. A spool that cannot be written
  holds them in memory, ~360 B per sample, not counted here; 74 B at 1
  sample and 24 B at 4, 127 B and 59 B in the same pair of runs before,
  since a batch's pixels, sub-pixel samples and filter weights are made
  for it and the points' sample indices are int32: what grows with the
  samples is now ~5 B per sample, the images 44 B per pixel. SAMPLE_BYTES
  stays a margin over that: a finer rule would count pixels and samples
  apart);
- the glossy bounce's secondary shading points (specular.py: every rough
  glossy point spawns RenderSettings.glossy_samples GGX rays whose hits
  the frame keeps until its tiles are shaded): ``SECONDARY_POINT_BYTES``
  per secondary point (measured on the interior at 8 glossy samples: the
  peak grew by 985 B per secondary point from 320x240 to 640x480, 510 B from
  80x60 to 160x120; 170 B of it is the kept point itself:
  ``python tools/bench/bench_glossy_memory.py``).
  Not counted: a tile's own work, which grows with the tile's points
  (about quadratically), not with the image: 358 MiB for a 64 x 64 tile of
  40,790 points at 320x240, 1,298 MiB for one of 73,787 at 640x480, per
  thread (SECONDARY_POINT_BYTES, 2.5x the frame's own ~400 B, covers some).
  How many there will be depends on how many pixels see a rough glossy
  surface, known only once rays are traced: ``check_secondary_points`` is
  called after each batch of camera rays but the last
  (render.CAMERA_BATCH_SAMPLES) and projects the points still to come
  from those traced so far, so an over-budget glossy render stops with
  NotEnoughMemory after its first batch instead of being killed by the OS.
  A render of one batch (at most CAMERA_BATCH_SAMPLES samples) is not
  projected.

"What is left" is the smaller of the memory available to new allocations
(Linux ``MemAvailable``) and, under ``RLIMIT_AS``, the limit minus the
process's current virtual size. Where neither can be read nothing is
refused. Worker processes have their own check (workers.check_memory: they
fall back to threads).
"""

from __future__ import annotations

import os

SAMPLE_BYTES = 160
SECONDARY_POINT_BYTES = 1000   # (510-985 B measured, docs/PERFORMANCE.md)
EMBREE_BASE_BYTES = 256 << 20
EMBREE_BYTES_PER_THREAD = 64 << 20
BASE_BYTES = 64 << 20   # headroom for numpy temporaries beside the estimate


class NotEnoughMemory(MemoryError):
    """A render that would need more memory than is left; the message says
    how much, for what, and what to lower."""


def _vm_size() -> int | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def address_space_left() -> int | None:
    """Bytes left under RLIMIT_AS (``ulimit -v``), None without a limit."""
    try:
        import resource
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return None
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    used = _vm_size()
    return None if used is None else soft - used


def available_bytes() -> int | None:
    """MemAvailable (workers.available_memory)."""
    from .workers import available_memory
    return available_memory()


def _gib(n: float) -> str:
    return f"{n / 2**30:.2f} GiB"


def check(resident: int, virtual: int, what: str, advice: str) -> None:
    """NotEnoughMemory when ``resident`` bytes exceed the available memory or
    ``virtual`` bytes (resident + reservations) the address space left."""
    free = available_bytes()
    if free is not None and resident + BASE_BYTES > free:
        raise NotEnoughMemory(f"{what} needs about {_gib(resident)}, but only {_gib(free)} of memory "
                              f"is available; {advice}")
    left = address_space_left()
    if left is not None and virtual + BASE_BYTES > left:
        raise NotEnoughMemory(f"{what} needs about {_gib(virtual)} of address space, but only {_gib(left)} "
                              f"are left under the process's limit (ulimit -v); {advice}")


def check_bvh(n_triangles: int, threads: int) -> None:
    """Before building Embree's BVH of ``n_triangles`` for ``threads``."""
    from .workers import BVH_BYTES_PER_TRIANGLE
    resident = BVH_BYTES_PER_TRIANGLE * int(n_triangles)
    virtual = resident + EMBREE_BASE_BYTES + EMBREE_BYTES_PER_THREAD * max(int(threads), 1)
    check(resident, virtual, f"the ray-tracing BVH of {n_triangles:,} triangles",
          "simplify the scene or free memory")


def check_pixels(width: int, height: int, spp: int, n_pixels: int | None = None) -> None:
    """Before the per-pixel buffers of a width x height x spp render
    (n_pixels: the pixels rendered, when only a region is)."""
    n = int(width) * int(height) if n_pixels is None else int(n_pixels)
    need = SAMPLE_BYTES * n * max(int(spp), 1)
    check(need, need, f"a {width}x{height} render with {spp} sample{'s' if spp > 1 else ''} per pixel",
          "lower the resolution or the samples per pixel")


def check_secondary_points(secondary: int, samples_done: int, samples_total: int, held_bytes: int,
                           glossy_samples: int, width: int, height: int) -> None:
    """After a batch of camera rays: ``secondary`` secondary points made by
    the first ``samples_done`` of ``samples_total`` samples (held_bytes: the
    frame's points so far held in memory; 0 when they are spooled to disk,
    render.SPOOL_POINTS, which reads a tile's rows and merges nothing). The
    points still to come are projected at the same rate,
    secondary / samples_done per sample; they need SECONDARY_POINT_BYTES
    each (conservative when spooled: ~170 B of it is the kept point itself,
    then on disk), plus held_bytes again for the merge of the batches' points:
    need = SECONDARY_POINT_BYTES * secondary * (samples_total - samples_done) / samples_done + held_bytes."""
    if secondary <= 0 or samples_done <= 0 or samples_done >= samples_total:
        return
    to_come = secondary * (samples_total - samples_done) / samples_done
    need = int(SECONDARY_POINT_BYTES * to_come) + int(held_bytes)
    total = secondary + to_come
    check(need, need, f"the glossy bounce of a {width}x{height} render ({glossy_samples} glossy samples: "
          f"about {total:,.0f} secondary shading points, {total / max(width * height, 1):.1f} per pixel)",
          "lower Glossy Samples (0: the glossy lobes lit by the lights alone), the resolution or "
          "the samples per pixel, or free memory")


class traced_peak:
    """``with traced_peak() as p: ...``: p.bytes, the peak of tracemalloc's
    traced memory inside the block over the memory traced at its start
    (numpy's arrays are traced), for benchmarks and tests (nothing at run
    time reads it; tracemalloc must be tracing). Nests: an enclosing block's
    peak still counts what an inner block's reset of the peak dropped."""

    _open: list = []

    def __enter__(self):
        import tracemalloc
        current, peak = tracemalloc.get_traced_memory()
        for outer in traced_peak._open:   # (reset_peak below drops their peak so far)
            outer._seen = max(outer._seen, peak)
        tracemalloc.reset_peak()
        self.start, self._seen, self.bytes = current, current, 0
        traced_peak._open.append(self)
        return self

    def __exit__(self, *exc):
        import tracemalloc
        traced_peak._open.remove(self)
        peak = max(tracemalloc.get_traced_memory()[1], self._seen)
        for outer in traced_peak._open:
            outer._seen = max(outer._seen, peak)
        self.bytes = peak - self.start   # bytes = max over the block of traced - traced at entry
        return False
