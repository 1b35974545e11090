"""Rough glass against Cycles 5.0.1: the Lightcuts engine on the rough glass
matched scenes of tests/addon/specular_scenes.py (pixel-centre sampling, spp
1, 32 glossy samples, as tests/addon/test_specular_cycles.py renders them)
against their converged references tests/data/cycles_spec_<kind>.exr, and
the same scenes with every Glass BSDF's roughness set to 0 (``--smooth``:
the glass as the engine rendered it before rough transmission).

    .venv/bin/python tools/bench/bench_rough_glass.py [KIND ...] [--smooth]

Prints, per scene, the mean relative luminance error, its bias, the
brightest pixel against Cycles' and the largest 4x4 block's error.

    .venv/bin/python tools/bench/bench_rough_glass.py [KIND ...] --inside-split 1 4 8 [--seeds 0 1 2] [--every 2]

renders each scene (exported once) by the core at each seed with each
value of lightcuts_core.specular.INSIDE_SPLIT (the glossy rays of a later
bounce inside a rough dielectric near total internal reflection; 1: one,
as the other later bounces), the values interleaved per seed, and prints
per value and seed the same figures, the panes' bottom-edge row's
brightest pixel (EDGE_ROW), the cost (secondary shading points, specular
rays, the hits whose glossy rays were split inside) and the render's wall
and CPU time (this process's and its workers'); then per value the
smallest of each over the seeds and its ratio to the first value's. --every K: only the pixels of every K-th row and column
(those of EDGE_ROW's parity: the row is among them), the figures over
those.

    .venv/bin/python tools/bench/bench_rough_glass.py rough_glass_backlit --hot-spot 4 --glossy-samples 64 1024 --seeds 0 1 2 3
    .venv/bin/python tools/bench/bench_rough_glass.py rough_glass_backlit --hot-spot 4 --cycles 8192 --seeds 3 4

renders the reference's N brightest pixels (the lamp's hot spot) alone:
by the core at each Glossy Samples value and seed (spp 1, the pixels'
sum against the reference's, its mean over the seeds and standard error),
or with --cycles S by Cycles (a border render of the 4 x 4 pixels about
them at S samples, the seeds Cycles'), against the reference's pixels.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# (this directory's cycles.py would shadow Blender's Cycles add-on)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]
sys.path[:0] = [os.path.join(ROOT, "tests", "addon"), os.path.join(ROOT, "tests", "data"), ROOT]

KINDS = ("rough_glass_pane", "rough_glass_sphere", "rough_glass_backlit", "beckmann_glass_pane",
         "rough_refraction_pane")
EDGE_ROW = 47   # the panes' bottom edge at 80 x 60 (tools/bench/bench_pane_edge.py)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kinds", nargs="*", default=list(KINDS))
    ap.add_argument("--smooth", action="store_true", help="render the glass with roughness 0")
    ap.add_argument("--inside-split", type=int, nargs="+", default=None,
                    help="compare these values of specular.INSIDE_SPLIT (core renders, interleaved)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--every", type=int, default=1, help="--inside-split: every K-th row and column only")
    ap.add_argument("--hot-spot", type=int, default=0, help="render the reference's N brightest pixels only")
    ap.add_argument("--glossy-samples", type=int, nargs="+", default=[64])
    ap.add_argument("--cycles", type=int, default=0, help="--hot-spot: by Cycles at this many samples")
    args = ap.parse_args(argv)
    if args.hot_spot:
        return hot_spot(args.kinds[0] if args.kinds != list(KINDS) else "rough_glass_backlit", args.hot_spot,
                        args.glossy_samples, args.seeds, args.cycles)
    if args.inside_split:
        return compare_inside_split(args.kinds, args.inside_split, args.seeds, args.every)
    import bpy
    import lightcuts_addon
    lightcuts_addon.register()
    import check_units
    import specular_scenes
    import test_specular_cycles as t
    build = specular_scenes.build_scene

    def build_smooth(kind):
        scene = build(kind)
        for mat in bpy.data.materials:
            for node in (mat.node_tree.nodes if mat.node_tree else []):
                if node.bl_idname == "ShaderNodeBsdfGlass":
                    node.inputs["Roughness"].default_value = 0.0
        return scene

    if args.smooth:
        specular_scenes.build_scene = build_smooth
    for kind in args.kinds:
        ref = t._reference(kind)
        img, _ = t.render_lightcuts(kind, pathlib.Path(tempfile.mkdtemp()), lightcuts_addon)
        s = check_units.compare(img, ref)
        y, yr = img @ t.LUMINANCE, ref @ t.LUMINANCE
        print(f"{kind}{' (as smooth glass)' if args.smooth else ''}: mean |rel err| {100 * s['mean_rel_err']:.2f}%, "
              f"bias {100 * s['bias']:+.2f}%, brightest {y.max():.4g} / Cycles {yr.max():.4g}, "
              f"largest 4x4 block {100 * t.block_errors(img, ref).max():.2f}%", flush=True)


def compare_inside_split(kinds, values, seeds, every=1):
    """The rough glass scenes rendered by the core with each INSIDE_SPLIT
    value at each seed (the module docstring)."""
    import dataclasses
    import time
    import bpy
    import numpy as np
    import lightcuts_addon
    lightcuts_addon.register()
    import check_units
    import specular_scenes
    import test_specular_cycles as t
    from lightcuts_addon import engine
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import render as R, specular as S
    saved = S.INSIDE_SPLIT
    split_hits = [0]
    glossy_rays = S._glossy_rays

    def counted(rows, split, *a, boost=None, **k):     # (the hits split inside, per render)
        if boost is not None:
            split_hits[0] += int(((split[rows] == 1) & boost[rows]).sum())
        return glossy_rays(rows, split, *a, boost=boost, **k)

    S._glossy_rays = counted
    for kind in kinds:
        scene = specular_scenes.build_scene(kind)
        scene.render.engine = "LIGHTCUTS"
        props = scene.lightcuts
        props.spp, props.light_budget, props.seed = 1, t.BUDGETS.get(kind, t.BUDGET), 0
        props.error = t.ERROR.get(kind, 0.02)
        if kind in t.GLOSSY_SAMPLES:
            props.glossy_samples = t.GLOSSY_SAMPLES[kind]
        lc = export_scene(bpy.context.evaluated_depsgraph_get(), props).scene
        base = engine.make_settings(props)
        first = EDGE_ROW % every
        ys, xs = np.mgrid[first:lc.height:every, first:lc.width:every]
        pixels = None if every == 1 else np.stack([xs.ravel(), ys.ravel()], 1)
        edge = (EDGE_ROW - first) // every
        ref = t._reference(kind)[first::every, first::every]
        yr = ref @ t.LUMINANCE
        best = {v: float("inf") for v in values}
        best_cpu = dict(best)
        for seed in seeds:
            for v in values:    # (interleaved: one render of each value per seed)
                S.INSIDE_SPLIT = v
                split_hits[0] = 0
                try:
                    t0, c0 = time.perf_counter(), time.process_time()
                    res = R.render(lc, dataclasses.replace(base, seed=seed), pixels=pixels)
                    dt = time.perf_counter() - t0
                    # (CPU: this process's threads and the worker processes')
                    cpu = time.process_time() - c0 + float(res.stats.worker_cpu_seconds or 0.0)
                    img = res.radiance[first::every, first::every, :3].astype(np.float64)
                finally:
                    S.INSIDE_SPLIT = saved
                best[v] = min(best[v], dt)
                best_cpu[v] = min(best_cpu[v], cpu)
                s = check_units.compare(img, ref)
                y = img @ t.LUMINANCE
                print(f"{kind} INSIDE_SPLIT {v} seed {seed}: mean |rel err| {100 * s['mean_rel_err']:.2f}%, "
                      f"bias {100 * s['bias']:+.2f}%, brightest {y.max():.4g} / Cycles {yr.max():.4g}, "
                      f"row {EDGE_ROW} brightest {y[edge].max():.3f} / {yr[edge].max():.3f}, "
                      f"largest 4x4 block {100 * t.block_errors(img, ref).max():.2f}%, {y.size} px, secondary "
                      f"points {res.stats.secondary_points}, specular rays {res.stats.specular_rays}, hits split "
                      f"inside {split_hits[0]}, {dt:.2f} s wall, {cpu:.2f} s CPU", flush=True)
        print(f"{kind}: best time " + ", ".join(
            f"INSIDE_SPLIT {v} {best[v]:.2f} s ({best[v] / best[values[0]]:.2f}x), CPU {best_cpu[v]:.2f} s "
            f"({best_cpu[v] / best_cpu[values[0]]:.2f}x)" for v in values), flush=True)
    S._glossy_rays = glossy_rays


def hot_spot(kind, count, glossy_samples, seeds, cycles_samples=0):
    """The reference's ``count`` brightest pixels of ``kind`` rendered alone
    (the module docstring)."""
    import dataclasses
    import bpy
    import numpy as np
    import lightcuts_addon
    lightcuts_addon.register()
    import specular_scenes
    import test_specular_cycles as t
    from tools.bench.cycles_reference import read_rgb
    yr = t._reference(kind) @ t.LUMINANCE
    top = np.argsort(yr.ravel())[::-1][:count]
    ys, xs = np.divmod(top, yr.shape[1])
    ref = yr[ys, xs]
    print(f"{kind}: the reference's {count} brightest pixels (x, y) {list(zip(xs.tolist(), ys.tolist()))}: "
          f"{np.round(ref, 2)}, {ref.sum() / yr.sum():.1%} of the image's light", flush=True)
    if cycles_samples:
        for seed in seeds:
            scene = specular_scenes.build_scene(kind)
            specular_scenes.cycles_settings_specular(scene, cycles_samples, seed)
            w, h = scene.render.resolution_x, scene.render.resolution_y
            scene.render.use_border, scene.render.use_crop_to_border = True, False
            scene.render.border_min_x, scene.render.border_max_x = (xs.min() - 1) / w, (xs.max() + 2) / w
            scene.render.border_min_y, scene.render.border_max_y = (h - ys.max() - 2) / h, (h - ys.min() + 1) / h
            scene.render.filepath = os.path.join(tempfile.mkdtemp(), "hot_spot.exr")
            bpy.ops.render.render(write_still=True)
            y = (read_rgb(scene.render.filepath) @ t.LUMINANCE)[ys, xs]
            print(f"Cycles {cycles_samples} samples seed {seed}: {np.round(y, 2)}, sum / the reference's "
                  f"{y.sum() / ref.sum() - 1:+.2%}", flush=True)
        return
    from lightcuts_addon import engine
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import render as R
    scene = specular_scenes.build_scene(kind)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp, props.light_budget, props.seed, props.error = 1, t.BUDGETS.get(kind, t.BUDGET), 0, \
        t.ERROR.get(kind, 0.02)
    lc = export_scene(bpy.context.evaluated_depsgraph_get(), props).scene
    base = dataclasses.replace(engine.make_settings(props), processes=False)
    pixels = np.stack([xs, ys], 1)
    for n in glossy_samples:
        sums = []
        for seed in seeds:
            res = R.render(lc, dataclasses.replace(base, seed=seed, glossy_samples=n), pixels=pixels)
            y = res.radiance[ys, xs, :3].astype(np.float64) @ t.LUMINANCE
            sums.append(y.sum() / ref.sum() - 1)
            print(f"{n} Glossy Samples seed {seed}: {np.round(y, 2)}, sum / the reference's {sums[-1]:+.2%}",
                  flush=True)
        sums = np.array(sums)
        se = sums.std(ddof=1) / np.sqrt(sums.size) if sums.size > 1 else float("nan")
        print(f"{n} Glossy Samples: mean over {sums.size} seeds {sums.mean():+.2%} (standard error {se:.2%})",
              flush=True)


if __name__ == "__main__":
    main()
