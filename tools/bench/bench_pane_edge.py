"""The rough glass panes' bottom-edge row against Cycles 5.0.1: the
matched scenes beckmann_glass_pane / rough_glass_pane of
tests/addon/specular_scenes.py (spp 1, pixel-centre sampling, the Glossy
Samples of tests/addon/test_specular_cycles.py unless --glossy-samples),
exported once, their pane's bottom-edge row (ROW) rendered by the core at
each seed, against tests/data/cycles_spec_<kind>.exr.

    .venv/bin/python tools/bench/bench_pane_edge.py KIND [--seeds 0 1 2] [--glossy-samples N] [--inside-split 8]

Prints per seed the row's brightest pixel and mean against Cycles', and
where the brightest pixel's light comes from: the emission its paths see
(lights' shapes, emitters) and its shading points by kind (the rough glass's
transmission lobes, the other points), each shaded exactly
(reference.reference_shade), and the path weight of its brightest lobe
point (its rho_s: the glass's colour x the path's throughput).
--inside-split N: specular.INSIDE_SPLIT = N.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# (this directory's cycles.py would shadow Blender's Cycles add-on)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]
sys.path[:0] = [os.path.join(ROOT, "tests", "addon"), os.path.join(ROOT, "tests", "data"), ROOT]

ROW = 47    # the pane's bottom edge at 80 x 60


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kind", choices=("beckmann_glass_pane", "rough_glass_pane"))
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2, 3])
    ap.add_argument("--glossy-samples", type=int, default=None)
    ap.add_argument("--inside-split", type=int, default=None, help="specular.INSIDE_SPLIT (the module's by default)")
    args = ap.parse_args(argv)
    import bpy  # noqa: F401
    import numpy as np
    import lightcuts_addon
    lightcuts_addon.register()
    import specular_scenes
    import test_specular_cycles as t
    from lightcuts_addon import engine
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import render as R, specular as S
    from lightcuts_core.microfacet import DIST_COLUMN, DIST_BECKMANN_TRANSMISSION, DIST_GGX_TRANSMISSION
    from lightcuts_core.reference import reference_shade

    if args.inside_split:
        S.INSIDE_SPLIT = args.inside_split
    scene = specular_scenes.build_scene(args.kind)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp, props.light_budget, props.seed, props.error = 1, t.BUDGET, 0, 0.02
    props.glossy_samples = args.glossy_samples or t.GLOSSY_SAMPLES[args.kind]
    lc = export_scene(bpy.context.evaluated_depsgraph_get(), props).scene
    base = dataclasses.replace(engine.make_settings(props), processes=False)
    yr = t._reference(args.kind) @ t.LUMINANCE
    pixels = np.stack([np.arange(lc.width), np.full(lc.width, ROW)], 1)
    for seed in args.seeds:
        settings = dataclasses.replace(base, seed=seed)
        caught = []
        trace = S.trace_camera_paths
        R.trace_camera_paths = lambda *a, **k: caught.append(trace(*a, **k)) or caught[-1]
        try:
            y = R.render(lc, settings, pixels=pixels).radiance[ROW, :, :3].astype(np.float64) @ t.LUMINANCE
        finally:
            R.trace_camera_paths = trace
        x = int(np.argmax(y))
        paths = caught[0]
        # the brightest pixel's sample (the batch's samples in tile order, one per pixel)
        ts = settings.resolve()[0].tile_size
        order = np.argsort((ROW // ts) * ((lc.width + ts - 1) // ts) + np.arange(lc.width) // ts, kind="stable")
        s = int(np.flatnonzero(order == x)[0])
        mine = np.flatnonzero(paths.sample == s)
        pts = paths.points.take(mine)
        renderer = R.Renderer(lc, seed=seed)
        try:
            lum = reference_shade(pts, lc, renderer.tracer, renderer.offset_scale).radiance @ t.LUMINANCE
        finally:
            renderer.close()
        lobe = np.zeros(len(mine), bool) if pts.ggx is None else np.isin(
            pts.ggx[:, DIST_COLUMN], (DIST_BECKMANN_TRANSMISSION, DIST_GGX_TRANSMISSION))
        # (a lobe point's rho_s: the glass's colour x its path's throughput)
        brightest_weight = (float(pts.specular[lobe][np.argmax(lum[lobe])].max()) if lobe.any() else 0.0)
        print(f"{args.kind} seed {seed}, {settings.glossy_samples} Glossy Samples, inside split "
              f"{S.INSIDE_SPLIT}: row {ROW} brightest "
              f"{y.max():.3f} / Cycles {yr[ROW].max():.3f} (image {yr.max():.3f}), mean {y.mean():.3f} / "
              f"{yr[ROW].mean():.3f}; its brightest pixel x = {x}: emission seen "
              f"{float(paths.emission[s] @ t.LUMINANCE):.3f}, transmission lobes {lum[lobe].sum():.3f} "
              f"({lobe.sum()} points, largest {lum[lobe].max(initial=0):.3f}), other points "
              f"{lum[~lobe].sum():.3f} ({(~lobe).sum()}); the brightest lobe point's path weight "
              f"{brightest_weight:.4f}", flush=True)


if __name__ == "__main__":
    main()
