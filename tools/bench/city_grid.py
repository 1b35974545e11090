"""The adaptive visibility grid on the night city (issue 16, item 1): a
region of the 1920 x 1080 frame, plain against a cold grid, end to end.

    .venv/bin/python -m tools.bench.city_grid [--npz /tmp/lc-city/city.npz] [--region X0,Y0,X1,Y1]
        [--modes plain cold warm] [--threads 2] [--max-cut 1000] [--profile]

The scene is tools.bench.city's export (146,348 lights, 2.46M triangles;
``python -m tools.bench.city --export CITY.blend CITY.npz``). One Renderer
(its BVH and light forest built before the clock), then one render per
mode in the order given, each on the same Renderer, the grid's rows each
with a fresh empty cache folder (``cold``) or the folder the last cold row
left (``warm``); the engine's defaults otherwise (block cuts, error 2%,
max cut 1000), in --threads worker processes. Prints per row wall and CPU
seconds (this process and the workers) of ``Renderer.render``, the grid
step's CPU seconds (FrameGridStats.seconds), the mean cut, the cells built
and the pilot's figures. --profile: the cold rows' grid step under
cProfile, timed in process CPU seconds (this process: the pilot and the
builds run here), the top 25 functions by cumulative time.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import os
import pstats
import sys
import tempfile
import time


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.city_grid", description=__doc__.split("\n")[0])
    parser.add_argument("--npz", default="/tmp/lc-city/city.npz")
    parser.add_argument("--region", default="912,513,1008,567", help="X0,Y0,X1,Y1 of the 1920 x 1080 frame")
    parser.add_argument("--modes", nargs="+", default=["plain", "cold"], choices=["plain", "cold", "warm"],
                        help="rows in this order (repeat them to interleave: plain cold plain cold)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--max-cut", type=int, default=1000)
    parser.add_argument("--error", type=float, default=0.02)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args(argv)

    from lightcuts_core import workers
    from lightcuts_core.camera import region_pixels
    from lightcuts_core.render import Renderer, RenderSettings
    from lightcuts_core.scene import load_scene
    region = tuple(int(v) for v in args.region.split(","))
    load = os.getloadavg()
    t0 = time.perf_counter()
    scene = load_scene(args.npz)
    renderer = Renderer(scene, threads=args.threads)
    workers.shared_pool(args.threads)
    print(f"# city_grid: load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores; "
          f"{scene.n_triangles:,} triangles, region {region} ({(region[2] - region[0]) * (region[3] - region[1]):,} "
          f"pixels), set-up {time.perf_counter() - t0:.1f} s; one run per row", flush=True)
    pixels = region_pixels(*region)
    cache_dir = None
    for mode in args.modes:
        if mode == "cold":
            cache_dir = tempfile.mkdtemp(prefix="lightcuts-city-grid-")
        kw = dict(visibility_grid=False) if mode == "plain" else dict(visibility_grid_adaptive=True,
                                                                       visibility_cache_dir=cache_dir)
        settings = RenderSettings(error=args.error, max_cut=args.max_cut, threads=args.threads, processes=True, **kw)
        prof = cProfile.Profile(time.process_time) if args.profile and mode == "cold" else None
        if prof is not None:
            import lightcuts_core.visgrid_frame as vf
            original = vf.frame_grid_shaded

            def profiled(*a, **k):
                prof.enable()
                try:
                    return original(*a, **k)
                finally:
                    prof.disable()
            vf.frame_grid_shaded = profiled
        w0, c0 = time.perf_counter(), time.process_time()
        res = renderer.render(settings, pixels=pixels)
        wall = time.perf_counter() - w0
        cpu = time.process_time() - c0 + res.stats.worker_cpu_seconds
        if prof is not None:
            vf.frame_grid_shaded = original
        fs = res.stats.visibility_frame
        line = (f"{mode:6s} | wall {wall:8.1f} s cpu {cpu:8.1f} s | preprocess {res.stats.times.preprocess:7.1f} s"
                f" | cut {res.stats.cut_mean:7.1f}")
        if fs is not None:
            p = fs.pilot
            line += (f" | grid step {fs.seconds:.1f} cpu s, cells {fs.cells_in_grid}/{fs.cells_needed} in grid, "
                     f"{fs.cells_built} built, {fs.cells_abandoned} past their budget, "
                     f"pilot's cuts of {fs.points_reused} points in the image")
            if p is not None:
                line += (f" | probe blocked {p.probe_blocked:.0%}, pilot's cuts' rays blocked {p.blocked_fraction:.0%},"
                         f" cost {p.cost:.0f} rays/cell saving "
                         f"{p.saving:.1f} rays/pt, {p.points} pts in {p.cells} cells, {p.seconds:.1f} cpu s")
        print(line, flush=True)
        if prof is not None:
            out = io.StringIO()
            pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(25)
            print(out.getvalue(), flush=True)
    renderer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
