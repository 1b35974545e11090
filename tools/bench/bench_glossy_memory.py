"""The glossy bounce's memory on the interior: peak per pixel, and what the
frame keeps per secondary point.

    .venv/bin/python tools/bench/bench_glossy_memory.py [--sizes 80x60,160x120] [--samples 0,8]

blend_scenes/interior.blend exported through the engine (bench_glossy.export),
rendered in this process (one thread, no worker processes: every
allocation is this process's) with RenderSettings.glossy_samples at each
--samples value. Printed per row, from tracemalloc (numpy's arrays are
traced): the render's peak over the memory before it, per pixel; the
camera paths the frame keeps (Renderer._camera_paths' result: the
primary and secondary ShadingPoints and their per-point arrays), their
bytes per shading point; the secondary points. A peak that grows with
the pixels is the frame's; one that does not is the tile's work (bounded
by the tile, CAMERA_BATCH_SAMPLES and the refiner): the largest tile's own
peak (workers.shade_tile's, over the memory at its start) is printed too.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tracemalloc

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]   # (bench_interior's note)
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]

from tools.bench import bench_glossy  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="80x60,160x120")
    ap.add_argument("--samples", default="0,8")
    args = ap.parse_args(argv)
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    from lightcuts_core import render as render_mod
    kept = {}
    original = render_mod.Renderer._camera_paths

    def camera_paths(self, *a, **k):   # the bytes of what the frame keeps of the camera paths
        before = tracemalloc.get_traced_memory()[0]
        out = original(self, *a, **k)
        kept["bytes"] = tracemalloc.get_traced_memory()[0] - before
        kept["points"] = len(out[2].points)
        return out

    render_mod.Renderer._camera_paths = camera_paths
    from lightcuts_core import workers
    shade_tile = workers.shade_tile
    tile_peak = {"bytes": 0, "points": 0}

    def shade_tile_traced(setup, tracer, task):   # the largest tile's own peak (threads=1: one at a time)
        start, peak_so_far = tracemalloc.get_traced_memory()
        tile_peak["render"] = max(tile_peak.get("render", 0), peak_so_far)   # (reset_peak drops it)
        tracemalloc.reset_peak()
        out = shade_tile(setup, tracer, task)
        peak = tracemalloc.get_traced_memory()[1] - start
        if peak > tile_peak["bytes"]:
            tile_peak.update(bytes=peak, points=len(task.points.position))
        return out

    workers.shade_tile = shade_tile_traced
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.split("x"))
        scene, engine_settings = bench_glossy.export(w, h)
        base = dataclasses.replace(engine_settings, processes=False, threads=1)
        renderer = render_mod.Renderer(scene, threads=1)
        try:
            for n in (int(s) for s in args.samples.split(",") if s):
                tile_peak.update(bytes=0, points=0, render=0)
                tracemalloc.start()
                before = tracemalloc.get_traced_memory()[0]
                res = renderer.render(dataclasses.replace(base, glossy_samples=n))
                peak = max(tracemalloc.get_traced_memory()[1], tile_peak["render"]) - before
                tracemalloc.stop()
                px = w * h
                print(f"interior {w}x{h}, glossy samples {n}: peak {peak / 2**20:.1f} MiB "
                      f"({peak / px:,.0f} B/pixel); camera paths kept {kept['bytes'] / 2**20:.1f} MiB, "
                      f"{kept['points']:,} shading points ({kept['bytes'] / max(kept['points'], 1):,.0f} B/point), "
                      f"secondary {res.stats.secondary_points:,} ({res.stats.secondary_points / px:.2f}/pixel), "
                      f"cut mean {res.cut_size.mean():.1f}; largest tile's own peak "
                      f"{tile_peak['bytes'] / 2**20:.1f} MiB ({tile_peak['points']:,} points, "
                      f"{tile_peak['bytes'] / max(tile_peak['points'], 1):,.0f} B/point)", flush=True)
        finally:
            renderer.close()


if __name__ == "__main__":
    main()
