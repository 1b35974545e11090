"""Benchmark: one frame's tiles on a local Dask cluster of 1 and of 2 worker
processes, what a render sends, and a model of the speed-up on 8, 32 and
128 workers for the conference room at 3840x2160 with indirect light.

    .venv/bin/python tools/bench/bench_cluster.py [--width 384 --height 192]
        [--lights 4000] [--vpls 0] [--repeat 2] [--target 3840x2160]
        [--bandwidth 1.25e9] [--latency 0.002] [--cache DIR]

Measured here (the conference room, indirect light, the defaults: block
cuts, the visibility grid from its cache): the wall time of the render on
`local:1` and on `local:2` (the clusters started and warmed first, not
timed), the bytes each render sends (the scattered set-up: scene, light
forest with the VPLs, visibility grid; every tile's shading points in and
its result out, pickled as Dask sends them), the time to scatter the
set-up, each tile's CPU seconds on its worker, the client's own time per
tile (writing the result into the image) and the client's serial phases
(camera rays and shading points, VPL tracing, light trees, the grid).

The model (printed with its assumptions) scales these to the target
resolution: the tiles' work by pixel count, the client's per-pixel
phases by pixel count, bytes per tile as measured (the same 64 px tiles),
the set-up as measured (the scene does not depend on the resolution), and
predicts T(N) for N single-thread workers.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import pickle
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.normpath(os.path.join(HERE, "..", "..")))

from lightcuts_core import cluster  # noqa: E402
from tools.bench.objscene import conference_scene  # noqa: E402
from lightcuts_core.raytrace import Tracer  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402


class MeasuredPool(cluster.ClusterPool):
    """A ClusterPool that also pickles what it sends and receives (as Dask
    does) and times the client's work per tile."""

    def run(self, setup, tasks, n_tiles, on_done, should_stop):
        self.cpu_at_tiles = time.process_time()   # (the render's phases before its tiles end here)
        c0 = time.process_time()
        self.setup_pickled = len(pickle.dumps(setup, protocol=5))
        self.task_bytes, self.result_bytes, self.tile_cpu, self.client_tile = [], [], [], []
        self.measuring_cpu = time.process_time() - c0   # (the bench's own pickling, not the render's)

        def measured_tasks(i):
            task = tasks(i)
            c0 = time.process_time()
            self.task_bytes.append(len(pickle.dumps(task, protocol=5)))
            self.measuring_cpu += time.process_time() - c0
            return task

        def measured_done(i, result, cpu, embree, rays):
            c0 = time.process_time()
            self.result_bytes.append(len(pickle.dumps((result, cpu, embree, rays), protocol=5)))
            self.measuring_cpu += time.process_time() - c0
            self.tile_cpu.append(cpu)
            c0 = time.process_time()
            on_done(i, result, cpu, embree, rays)
            self.client_tile.append(time.process_time() - c0)

        self.t_run = time.perf_counter()
        try:
            return super().run(setup, measured_tasks, n_tiles, measured_done, should_stop)
        finally:
            self.t_run = time.perf_counter() - self.t_run


def render_on(scheduler, scene, settings, renderer):
    pool = MeasuredPool(cluster.connect(scheduler), scheduler)
    original = cluster.tile_pool
    cluster.tile_pool = lambda s: pool
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        result = renderer.render(dataclasses.replace(settings, scheduler=scheduler))
        wall = time.perf_counter() - t0
        # The client's CPU (all its threads) before the first tile: camera
        # rays and shading points (the set-ups are reused); during the
        # tiles: Dask's client thread, beside the per-tile bookkeeping.
        pool.client_serial_cpu = pool.cpu_at_tiles - c0
        pool.client_during_cpu = (time.process_time() - pool.cpu_at_tiles - pool.measuring_cpu
                                  - sum(pool.client_tile))
    finally:
        cluster.tile_pool = original
    assert not result.warnings, result.warnings
    return wall, result, pool


def _warm_up():
    import lightcuts_core.workers  # noqa: F401
    import lightcuts_core.blockcuts  # noqa: F401


def model(m, n_workers, bandwidth, latency):
    """Predicted wall seconds of one frame on n single-thread workers; m: the
    measured figures scaled to the target (see main's printed assumptions)."""
    tiles = m["tiles"]
    work = m["tile_cpu_total"]
    # Tiles are list-scheduled: the makespan is at least work/N and at
    # least the longest tile; the last wave adds on average half a tile.
    compute = work / n_workers + (0.5 * m["tile_cpu_mean"] if n_workers > 1 else 0.0)
    compute = max(compute, m["tile_cpu_max"])
    # The client's link carries every tile in and out (the set-up aside);
    # the client writes every result. Both overlap the workers' compute,
    # so each is a throughput bound, not a sum.
    link = tiles * (m["task_bytes_mean"] + m["result_bytes_mean"]) / bandwidth
    client = tiles * (m["client_tile_mean"] + 2 * latency / max(1, n_workers))
    tiles_phase = max(compute, link, client)
    # The set-up: the client sends one copy, the workers pass it on
    # (Dask's replicate: each holder serves others in rounds; a binary
    # tree is assumed: ceil(log2 N) + 1 rounds of setup/bandwidth).
    scatter = (math.ceil(math.log2(n_workers)) + 1) * m["setup_bytes"] / bandwidth if n_workers > 1 \
        else m["setup_bytes"] / bandwidth
    # Each worker builds its BVH once per set-up, all in parallel; before
    # its first tile.
    return m["client_serial"] + scatter + m["bvh_seconds"] + tiles_phase, dict(
        compute=compute, link=link, client=client, scatter=scatter)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--width", type=int, default=384)
    p.add_argument("--height", type=int, default=192)
    p.add_argument("--lights", type=int, default=4000)
    p.add_argument("--vpls", type=int, default=0, help="VPL budget (0: auto, 8 x the lights)")
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--target", default="3840x2160")
    p.add_argument("--cache", help="visibility-grid cache folder (default: a new temporary one)")
    p.add_argument("--bandwidth", type=float, default=1.25e9, help="bytes/s of every link (10 Gbit/s)")
    p.add_argument("--latency", type=float, default=0.002, help="seconds per task round trip")
    args = p.parse_args(argv)
    tw, th = (int(v) for v in args.target.split("x"))

    scene = conference_scene(n_lights=args.lights, width=args.width, height=args.height)
    cache = args.cache or tempfile.mkdtemp(prefix="lightcuts-bench-cluster-")
    # (the whole visibility grid, from its cache, as when docs/CLUSTER.md was measured)
    settings = RenderSettings(indirect=True, vpl_count=args.vpls, visibility_cache_dir=cache,
                              visibility_grid_adaptive=False)
    print(f"# conference room {args.width}x{args.height}, {args.lights} lights, indirect light, "
          f"tiles {settings.tile_size} px; {os.cpu_count()} cores here, load average "
          f"{os.getloadavg()[0]:.1f} (other work on the machine)")

    # The client's set-up phases, once (VPLs traced, trees built, the grid
    # built and cached); every render below reuses them (Renderer keeps them).
    renderer = Renderer(scene, threads=None, seed=settings.seed)
    t0 = time.perf_counter()
    setup = renderer.light_setup(settings)
    grid = renderer.visibility_grid(cache, setup)
    grid_build = float(grid.stats.get("seconds", 0.0))   # (as built, also when loaded from the cache)
    first = renderer.times.as_dict()
    print(f"client set-up: {time.perf_counter() - t0:.1f} s; {setup.scene.n_vpl} VPLs "
          f"{first.get('vpl_generation', 0):.1f} s, trees {first.get('tree_build', 0):.2f} s, "
          f"visibility grid {first.get('preprocess', 0):.1f} s ({'from the cache, ' if grid.from_cache else ''}"
          f"built in {grid_build:.1f} s)")

    t0 = time.perf_counter()
    Tracer(scene.tri_vertices, threads=1).close()
    bvh_seconds = time.perf_counter() - t0

    walls = {1: [], 2: []}
    pools = {}
    for n in (1, 2):
        t0 = time.perf_counter()
        c = cluster.connect(f"local:{n}")
        c.wait_for_workers(n)
        c.run(_warm_up)   # (the workers import the core before the timed renders)
        print(f"local:{n} started in {time.perf_counter() - t0:.1f} s")
    results = {}
    for _ in range(args.repeat):
        for n in (1, 2):
            wall, result, pool = render_on(f"local:{n}", scene, settings, renderer)
            walls[n].append(wall)
            pools[n] = pool
            results[n] = result
            print(f"local:{n}: {wall:.2f} s wall, {result.stats.worker_cpu_seconds:.1f} s CPU on the workers, "
                  f"scatter {pool.stats.scatter_seconds:.3f} s")
    import numpy as np
    assert np.array_equal(results[1].radiance, results[2].radiance)
    speedup = statistics.median(walls[1]) / statistics.median(walls[2])
    cpu1 = statistics.mean(pools[1].tile_cpu) * len(pools[1].tile_cpu)
    print(f"speed-up local:1 -> local:2: x{speedup:.2f} wall (medians of {args.repeat}; the same image); "
          f"tile CPU {cpu1:.1f} s on 1 worker, {sum(pools[2].tile_cpu):.1f} s on 2")

    pool = pools[2]
    res = results[2]
    n_tiles = len(pool.tile_cpu)
    mb = 1 / 2**20
    print(f"bytes per render: set-up {pool.setup_pickled * mb:.1f} MiB scattered once "
          f"(arrays {pool.stats.setup_bytes * mb:.1f} MiB) in {pool.stats.scatter_seconds:.3f} s to 2 workers; "
          f"tiles in {sum(pool.task_bytes) * mb:.1f} MiB ({statistics.mean(pool.task_bytes) / 1024:.0f} KiB "
          f"each), results out {sum(pool.result_bytes) * mb:.1f} MiB "
          f"({statistics.mean(pool.result_bytes) / 1024:.0f} KiB each), {n_tiles} tiles")
    print(f"per tile: worker CPU mean {statistics.mean(pool.tile_cpu):.3f} s (max {max(pool.tile_cpu):.3f}), "
          f"client {1000 * statistics.mean(pool.client_tile):.2f} ms CPU; worker BVH build {bvh_seconds:.3f} s")
    print(f"client before the tiles (camera rays, shading points): {pool.client_serial_cpu:.2f} s CPU "
          f"({res.stats.times.camera_rays:.2f} s wall); during the tiles: {pool.client_during_cpu:.2f} s CPU "
          f"beside the per-tile bookkeeping (Dask's client thread) over {pool.t_run:.1f} s wall")

    # -- the model ---------------------------------------------------------------
    scale = (tw * th) / (args.width * args.height)
    ts = settings.tile_size
    tiles_target = math.ceil(tw / ts) * math.ceil(th / ts)
    px_per_tile_here = args.width * args.height / n_tiles
    px_per_tile_target = tw * th / tiles_target
    tile_scale = px_per_tile_target / px_per_tile_here
    cpu_mean = statistics.mean(pool.tile_cpu) * tile_scale
    # (clamp probe and trees: as measured; grid: from the shared cache)
    serial_fixed = first.get("vpl_generation", 0.0) + first.get("tree_build", 0.0)
    m = dict(tiles=tiles_target, tile_cpu_total=cpu_mean * tiles_target, tile_cpu_mean=cpu_mean,
             tile_cpu_max=max(pool.tile_cpu) * tile_scale,
             task_bytes_mean=statistics.mean(pool.task_bytes) * tile_scale,
             result_bytes_mean=statistics.mean(pool.result_bytes) * tile_scale,
             client_tile_mean=statistics.mean(pool.client_tile) * tile_scale,
             setup_bytes=pool.setup_pickled, bvh_seconds=bvh_seconds,
             client_serial=pool.client_serial_cpu * scale + serial_fixed)
    print(f"\n# model: the conference room at {tw}x{th}, indirect light, {tiles_target} tiles of {ts} px")
    print("assumptions: tile work scales with its pixels (measured CPU per tile x pixels per tile; the same "
          "per-pixel cost at the target resolution), workers of one thread each like the ones measured; "
          f"every link {args.bandwidth / 1e9:.2f} GB/s, {1000 * args.latency:.0f} ms per task round trip; "
          "tiles in and results out pass the client's link, overlapped with the work (a throughput bound); "
          "the set-up scattered once and passed on between workers in ceil(log2 N)+1 rounds; each worker "
          "builds its BVH once; the client's CPU before the tiles (camera rays and shading points; CPU "
          "seconds of all its threads, as if on one core) scales with the pixels and runs before the tiles "
          "(serial), with its VPL tracing and light trees as measured; the visibility grid "
          "comes from the shared cache (built once per scene state; "
          f"{grid_build:.1f} s here when it must be built, then serial too)")
    print(f"scaled: {m['tile_cpu_total']:.0f} s of tile work ({cpu_mean:.2f} s/tile), client serial "
          f"{m['client_serial']:.1f} s, set-up {m['setup_bytes'] * mb:.1f} MiB, "
          f"{(m['task_bytes_mean'] + m['result_bytes_mean']) * mb:.2f} MiB per tile in+out, "
          f"client {1000 * m['client_tile_mean']:.1f} ms per tile")
    t1, _ = model(m, 1, args.bandwidth, args.latency)
    print(f"{'workers':>8} {'T (s)':>9} {'speed-up':>9} {'efficiency':>10}   compute / link / client / scatter (s)")
    for n in (1, 2, 8, 32, 128):
        tn, parts = model(m, n, args.bandwidth, args.latency)
        print(f"{n:>8} {tn:>9.1f} {t1 / tn:>9.1f} {t1 / tn / n:>10.2f}   {parts['compute']:.1f} / "
              f"{parts['link']:.1f} / {parts['client']:.1f} / {parts['scatter']:.2f}")
    tn, _ = model(dict(m, client_serial=serial_fixed), 32, args.bandwidth, args.latency)
    t1c, _ = model(dict(m, client_serial=serial_fixed), 1, args.bandwidth, args.latency)
    print(f"  were the camera rays traced on the workers (not done: the client traces them): 32 workers "
          f"x{t1c / tn:.1f} (efficiency {t1c / tn / 32:.2f})")
    grid = grid_build
    for n in (8, 32, 128):
        tn, _ = model(dict(m, client_serial=m["client_serial"] + grid), n, args.bandwidth, args.latency)
        print(f"  with the grid built in this render ({grid:.1f} s serial): {n} workers x{(t1 + grid) / tn:.1f} "
              f"(efficiency {(t1 + grid) / tn / n:.2f})")
    cluster.close_clients()
    return 0


if __name__ == "__main__":
    sys.exit(main())
