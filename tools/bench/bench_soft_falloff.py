"""Soft Falloff's shadow outline against Cycles (lightcuts_core/sphere_lights.py).

    .venv/bin/python tools/bench/bench_soft_falloff.py [--radius 0.3 0.45 0.6] [--samples 2048]
        [--ref-dir /tmp/lightcuts_soft_refs]

With Soft Falloff Cycles 5.0.1 samples a point light of radius r as a disk
of radius r through its centre facing the shaded point (kernel/light/
point.h); the engine keeps the sphere's oriented lights, multiplies them
by the disk's factor d^2 / (d^2 + r^2) and ends their shadow rays on the
disk (sphere_lights.soft_falloff_rays; before, on the sphere: the
sphere's outline, half-angle asin(r/d) against the disk's atan(r/d)). The
sphere-light matched scene (tests/data/sphere_scenes.py: PointWarm by
BoxA, 1.2 m above the floor) with PointWarm's radius set to each
--radius, Soft Falloff on and off, rendered by Cycles (--samples,
pixel-centre sampling, cached in --ref-dir) and by the engine (spp 1,
4,096 lights, error 0.005, as tests/addon/test_sphere_light.py;
LC_NO_GRID=1: without the visibility grid). Prints the mean relative
luminance error, bias and 95th percentile over the lit pixels
(check_units.compare), and the mean, bias and largest relative error
over the "horizon" pixels: where Cycles' Soft
Falloff image differs from its own sphere image by more than 5% against
their neighbourhood's ratio (measured: BoxA's side face, whose horizon
the light straddles, where d^2 / (d^2 + r^2) alone is not exact: the
disk and the sphere are cut differently by the horizon;
sphere_lights.horizon_factor). Soft Falloff off (the
sphere, which the engine renders as Cycles does) is the control. (A
radius above ~0.64 m puts the sphere into BoxA's top corner: no longer a
valid scene.)
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon"), os.path.join(ROOT, "tests", "data")]

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def _scene(radius, soft):
    import bpy
    import sphere_scenes
    scene = sphere_scenes.build_sphere_scene(soft=soft)
    bpy.data.objects["PointWarm"].data.shadow_soft_size = radius
    bpy.context.view_layer.update()
    return scene


def _cycles(radius, soft, samples, path):
    import matched_scenes
    from tools.bench.cycles_reference import two_seed_reference
    return two_seed_reference(lambda: _scene(radius, soft), matched_scenes.cycles_settings, samples, path)


def _lightcuts(radius, soft):
    from blender_scenes import render_with_lightcuts
    scene = _scene(radius, soft)
    scene.render.engine = "LIGHTCUTS"
    p = scene.lightcuts
    p.light_budget, p.error, p.use_processes = 4096, 0.005, False
    if os.environ.get("LC_NO_GRID"):
        p.use_visibility_grid = False
    return render_with_lightcuts(scene)["result"].radiance.astype(np.float64)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radius", type=float, nargs="+", default=[0.3, 0.45, 0.6])
    ap.add_argument("--samples", type=int, default=2048)
    ap.add_argument("--ref-dir", default="/tmp/lightcuts_soft_refs")
    args = ap.parse_args(argv)
    import check_units
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    os.makedirs(args.ref_dir, exist_ok=True)
    print(f"{'radius':>6} {'soft':>5} {'mean':>7} {'bias':>7} {'p95':>7} {'horizon px':>10} "
          f"{'hor. mean':>9} {'hor. bias':>9} {'hor. max':>8}", flush=True)
    for r in args.radius:
        refs = {soft: _cycles(r, soft, args.samples, os.path.join(args.ref_dir, f"soft{int(soft)}_{r:g}.exr"))
                for soft in (False, True)}
        ys, yh = refs[True] @ LUMINANCE, refs[False] @ LUMINANCE
        lit = yh > 0.01 * yh.mean()
        # the factor is smooth; where it is not exact shows as a relative difference
        # of the two images that varies from pixel to pixel: compare each to
        # its 5x5 neighbourhood's ratio
        ratio = np.where(lit, ys / np.maximum(yh, 1e-12), 1.0)
        from numpy.lib.stride_tricks import sliding_window_view
        pad = np.pad(ratio, 2, mode="edge")
        local = np.median(sliding_window_view(pad, (5, 5)), axis=(2, 3))
        horizon = lit & (np.abs(ratio / np.maximum(local, 1e-12) - 1) > 0.05)
        for soft in (False, True):
            img = _lightcuts(r, soft)
            st = check_units.compare(img, refs[soft])
            y, yr = img @ LUMINANCE, refs[soft] @ LUMINANCE
            pm = horizon & (yr > 0)
            rel = np.abs(y[pm] - yr[pm]) / yr[pm] if pm.any() else np.zeros(1)
            bias = (y[pm] - yr[pm]).sum() / yr[pm].sum() if pm.any() else 0.0
            print(f"{r:6.2f} {'on' if soft else 'off':>5} {100 * st['mean_rel_err']:6.2f}% {100 * st['bias']:+6.2f}% "
                  f"{100 * st['p95_rel_err']:6.2f}% {int(pm.sum()):10d} {100 * rel.mean():8.2f}% "
                  f"{100 * bias:+8.2f}% {100 * rel.max():7.2f}%", flush=True)


if __name__ == "__main__":
    main()
