"""The GGX lobes' Fresnel bound (bounds.ggx_fresnel_bound) against the
bound it replaced (F <= A+ + B+ + C+ = rho_s), in one run.

    .venv/bin/python tools/bench/bench_fresnel_bound.py [--size 160x120] [--block-cuts 1]

blend_scenes/interior.blend (a Principled wood floor of roughness 0.35, a
glass door, a mirror, 2,304 ceiling lamps) exported once through the
add-on at the benchmark's settings (tools/bench/bench_interior.py: direct
light plus specular bounces, no diffuse bounces), then rendered in this
process (one thread, no worker processes, so that the CPU time is this
process's) with the old bound and with the new one, in turn (the old
one for blocks: max K A + max K B+ + max K C+ over the block's points,
blockcuts.group_upper_bound_mg with c_lo = 0 and F_d <= 1). Prints the
mean cut, the CPU seconds of each and the images' mean relative
difference (both are within the same error criterion of the exact
result; the difference is not an error against Cycles).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]

import bpy  # noqa: E402
import numpy as np  # noqa: E402


def old_bound(t, cos_back_ub):
    """The bound before: F <= A+ + B+ + C+ (the points' ``specular``)."""
    return np.maximum(t[:, 2:5], 0) + np.maximum(t[:, 5:8], 0) + np.maximum(t[:, 8:11], 0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--block-cuts", type=int, default=1)
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    import lightcuts_addon
    lightcuts_addon.register()
    from tools.bench.bench_interior import load
    from lightcuts_addon.engine import make_settings
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import bounds
    from lightcuts_core.render import render
    scene, _ = load(width, height)
    scene.render.engine = "LIGHTCUTS"
    depsgraph = bpy.context.evaluated_depsgraph_get()
    exported = export_scene(depsgraph, scene.lightcuts)
    settings = dataclasses.replace(make_settings(scene.lightcuts), threads=1, processes=False,
                                   block_cuts=bool(args.block_cuts), scheduler=None)
    print(f"interior {width}x{height}: {exported.scene.n_lights} lights, error {settings.error}, "
          f"block cuts {settings.block_cuts}")
    from lightcuts_core import blockcuts
    new = (bounds.ggx_fresnel_bound, blockcuts.fresnel_interval, blockcuts.fresnel_dielectric_ub)
    # the blocks' old factor: c_lo = 0 and F_d <= 1, max K A + max K B+ + max K C+
    old = (old_bound, lambda cb: (cb * 0, cb * 0 + 1, cb * 0), lambda c_lo, eta: c_lo * 0 + 1)
    images = {}
    for name, fns in (("old (rho_s)", old), ("new (per node)", new)):
        bounds.ggx_fresnel_bound, blockcuts.fresnel_interval, blockcuts.fresnel_dielectric_ub = fns
        try:
            c0, t0 = time.process_time(), time.perf_counter()
            result = render(exported.scene, settings)
            cpu, wall = time.process_time() - c0, time.perf_counter() - t0
        finally:
            bounds.ggx_fresnel_bound, blockcuts.fresnel_interval, blockcuts.fresnel_dielectric_ub = new
        images[name] = np.asarray(result.radiance, np.float64)[..., :3]
        s = result.stats
        print(f"{name:15s} cut mean {s.cut_mean:7.1f}  max {s.cut_max:5d}  shadow rays/px "
              f"{s.shadow_rays_per_pixel:7.1f}  {cpu:6.1f} s CPU  {wall:6.1f} s wall")
    a, b = images.values()
    la, lb = a @ [0.2126, 0.7152, 0.0722], b @ [0.2126, 0.7152, 0.0722]
    m = la > 0.01 * la.mean()
    print(f"images: mean relative difference {np.mean(np.abs(la - lb)[m] / la[m]):.4%} "
          f"(max {np.max(np.abs(la - lb)[m] / la[m]):.2%})")


if __name__ == "__main__":
    main()
