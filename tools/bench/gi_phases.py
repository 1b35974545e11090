"""Where Lightcuts' time and error go with indirect light: CPU seconds per
part of a render and the error against a converged Cycles render, for a few
variants of the settings.

    .venv/bin/python -m tools.bench.gi_phases --ref EXR --ref-noise E [--scale 25]
        [--blend FILE] [--variant "key=value key=value" ...]

Exports blend_scenes/conference.blend at --scale once (the add-on's export,
materials as in the file) and renders it in this process, one thread (so
that each part's CPU seconds are its own): the engine's defaults with
indirect light, then each --variant (RenderSettings fields, e.g.
"vpl_count=129204", "error=0.005", "vpl_compensation=16", "seed=1"). CPU
seconds (time.process_time, Embree's threads included) of: tracing the VPLs
(instant_radiosity.generate_vpls), the light forests, the clamp's probe
(instant_radiosity.clamped_energy_fraction), the camera rays with the
clamp's compensation rays, and the tiles (cuts, shadow rays, shading);
then the cut and the errors against --ref (the converged Cycles render of
tools/bench/gi.py, e.g. its cache file cycles_ref_*.exr, and its noise
from the .json beside it: RMSE corrected subtracts it in quadrature).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from tools.bench.gi import DEFAULT_BLEND, error_concentration, mean_rel_err, open_scene, rel_rmse


def _timed(owner, name, label, acc):
    """Wrap owner.name to add its CPU seconds to acc[label]."""
    inner = getattr(owner, name)

    def wrapper(*args, **kwargs):
        c0 = time.process_time()
        try:
            return inner(*args, **kwargs)
        finally:
            acc[label] = acc.get(label, 0.0) + time.process_time() - c0
    setattr(owner, name, wrapper)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blend", default=DEFAULT_BLEND)
    parser.add_argument("--scale", type=int, default=25, help="resolution percentage of 640 x 480")
    parser.add_argument("--ref", required=True, help="the converged Cycles render (EXR) at this scale")
    parser.add_argument("--ref-noise", type=float, default=0.0, help="its relative RMSE noise (e.g. 0.0227)")
    parser.add_argument("--variant", action="append", default=[],
                        help='RenderSettings fields, "key=value key=value" (repeatable)')
    args = parser.parse_args(argv)
    import bpy
    from lightcuts_addon import register
    register()
    from lightcuts_addon.engine import make_settings
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import clamp_compensation, instant_radiosity, lightforest, render, workers
    from lightcuts_core.shading import LUMINANCE64
    from tools.bench.cycles_reference import read_rgb

    acc: dict = {}
    _timed(instant_radiosity, "generate_vpls", "VPLs", acc)
    _timed(instant_radiosity, "clamped_energy_fraction", "probe", acc)
    _timed(lightforest.LightForest, "build", "forests", acc)
    _timed(render.Renderer, "_camera_paths", "camera+comp. rays", acc)
    _timed(workers, "shade_tile", "tiles", acc)
    scene = open_scene(args.blend, args.scale)
    scene.lightcuts.use_indirect = True
    scene.lightcuts.use_visibility_grid = False      # (as gi.py: plain cuts)
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), scene.lightcuts)
    base = dataclasses.replace(make_settings(scene.lightcuts), processes=False, threads=1)
    ref = read_rgb(args.ref)
    yr = ref @ LUMINANCE64
    print(f"gi_phases: {exported.scene.width} x {exported.scene.height}, one thread, against {args.ref} "
          f"(noise {100 * args.ref_noise:.2f}%)")
    print("| variant | cut | CPU s | VPLs | forests | probe | camera+comp. rays | tiles | RMSE corr. | mean rel. "
          "| lum. / Cycles | worst 1% |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for variant in ["defaults"] + args.variant:
        settings = base
        if variant != "defaults":
            for item in variant.split():
                key, value = item.split("=")
                kind = type(getattr(settings, key))
                settings = dataclasses.replace(settings, **{key: value in ("1", "true", "True") if kind is bool
                                                            else kind(value)})
        acc.clear()
        c0 = time.process_time()
        renderer = render.Renderer(exported.scene, threads=1, seed=settings.seed)
        try:
            res = renderer.render(settings)
        finally:
            renderer.close()
        cpu = time.process_time() - c0
        img = res.radiance.astype(np.float64)
        e = rel_rmse(img, ref)
        corr = math.sqrt(max(e * e - args.ref_noise ** 2, 0.0))
        lum = float((img @ LUMINANCE64).sum() / yr.sum())
        parts = " | ".join(f"{acc.get(k, 0.0):.2f}" for k in ("VPLs", "forests", "probe", "camera+comp. rays",
                                                              "tiles"))
        print(f"| {variant} | {res.stats.cut_mean:.1f} | {cpu:.1f} | {parts} | {100 * corr:.2f}% | "
              f"{100 * mean_rel_err(img, ref):.2f}% | {lum:.4f} | {100 * error_concentration(img, ref):.0f}% |",
              flush=True)


if __name__ == "__main__":
    main()
