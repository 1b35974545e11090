"""The glossy bounce's samples on the textured interior: noise against cost.

    .venv/bin/python tools/bench/bench_glossy.py [--size 80x60] [--samples 0,1,2,4,8]
        [--ref-samples 512] [--cache DIR] [--pixel-threshold off,on]

blend_scenes/interior.blend exported once through the engine (the matched
tests' settings, tools/bench/bench_interior.load), then rendered in this
process (one thread, no worker processes: CPU seconds comparable between
rows) with RenderSettings.glossy_samples at each --samples value, twice
(seeds 0 and 1). Printed per value: CPU seconds of the seed-0 render,
secondary shading points, mean cut size per pixel, the floor's (bottom
quarter's) mean luminance against the Cycles reference's
(bench_interior.reference, cached), the mean relative error against the
reference (pixels above 1% of its mean), and Lightcuts' own noise: the
mean of |a - b| / 2 / reference over the same pixels, a and b the two
seeds' images. --pixel-threshold: each value's rows with
RenderSettings.pixel_threshold off (each secondary point against its own
estimate, before issue 13) and on (against its share of its pixel's,
pixel_threshold.py), in the same process.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]   # (bench_interior's note)
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from tools.bench import bench_interior as bi  # noqa: E402


def export(width, height):
    """The interior's core Scene and RenderSettings as the engine makes them."""
    scene, _ = bi.load(width, height)
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.glossy_samples = 0
    engine = importlib.import_module("lightcuts_addon.engine")
    engine.LAST_RENDER = {}
    engine.KEEP_EXPORT = True   # (LAST_RENDER keeps the exported scene only with it, 3c025d6)
    bpy.ops.render.render()
    if engine.LAST_RENDER.get("error") or engine.LAST_RENDER.get("scene") is None:
        raise SystemExit(f"export failed: {engine.LAST_RENDER.get('error')}")
    return engine.LAST_RENDER["scene"], engine.make_settings(scene.lightcuts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="80x60")
    ap.add_argument("--samples", default="0,1,2,4,8")
    ap.add_argument("--ref-samples", type=int, default=512)
    ap.add_argument("--cache", default=os.path.join("/tmp", "lightcuts_bench_interior"))
    ap.add_argument("--pixel-threshold", default="on", help="comma-separated on/off")
    args = ap.parse_args(argv)
    modes = [m.strip() == "on" for m in args.pixel_threshold.split(",") if m.strip()]
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    from lightcuts_core.render import Renderer
    w, h = (int(v) for v in args.size.split("x"))
    ref, e_ref, _, _, cached = bi.reference(w, h, args.ref_samples, 2, args.cache)
    print(f"interior {w}x{h}; Cycles reference {args.ref_samples} spp{' (cached)' if cached else ''}, "
          f"its own mean relative error {100 * e_ref:.2f}%", flush=True)
    scene, engine_settings = export(w, h)
    base = dataclasses.replace(engine_settings, processes=False, threads=1)
    yr = ref @ bi.LUMINANCE
    mask = yr > 0.01 * yr.mean()
    q = h - h // 4
    renderer = Renderer(scene, threads=1)
    try:
        for n, mode in ((int(s), m) for s in args.samples.split(",") if s for m in modes):
            images = []
            for seed in (0, 1):
                c0 = time.process_time()
                res = renderer.render(dataclasses.replace(base, glossy_samples=n, seed=seed, pixel_threshold=mode))
                if seed == 0:
                    cpu, first = time.process_time() - c0, res
                images.append(res.radiance.astype(np.float64) @ bi.LUMINANCE)
            mean_rel, _ = bi.errors(first.radiance.astype(np.float64), ref)
            own = float(np.mean(np.abs(images[0] - images[1])[mask] / 2 / yr[mask]))
            print(f"glossy samples {n}, pixel threshold {'on' if mode else 'off'}: {cpu:.2f} CPU s, "
                  f"cut selection {first.stats.times.cut_selection:.2f} s, secondary points {first.stats.secondary_points}, "
                  f"cut {first.cut_size.mean():.1f}, floor {images[0][q:].mean():.4f} (Cycles "
                  f"{yr[q:].mean():.4f}), mean relative error {100 * mean_rel:.2f}%, own noise "
                  f"{100 * own:.2f}%", flush=True)
    finally:
        renderer.close()


if __name__ == "__main__":
    main()
