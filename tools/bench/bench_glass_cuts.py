"""Cut growth with many lights behind rough glass (issue 13, item 4): the
core scene of tests/core/test_specular._pane_scene (a closed glass slab 0.1
thick, IOR 1.5, before a sunlit wall) with N point lights (or N small area
lights facing the pane) scattered between the slab and the wall, rendered
by Lightcuts (error 2%, per-point cuts for the refraction rays' points)
with the slab a rough Glass BSDF (its transmission lobe shades the lights,
dielectric.py) and with the slab an opaque diffuse 0.5 (the lights behind
it light nothing of it).

    .venv/bin/python tools/bench/bench_glass_cuts.py [--lights 1000 4000] [--rough 0.3 0.6]
        [--kind omni|area] [--size 96 72] [--thin] [--grid] [--both] [--peak]

Prints per (pane, N): cut_mean, shadow rays per pixel, the (point, node)
pairs bounded (bounds.error_bound calls, per shading point), the render
time and its cut selection, shadow ray and shading phases (summed over
threads). --both: the glass also with its transmission bound at the peak
(as before the bound off the peak, 2026-12-25), in the same run. --peak: the micro-bench instead: for random transmission lobes
(tests/core/test_transmission_lobe.transmission_points) and tiny boxes of
lights at an angle off the smooth refraction direction, the median and
maximum ratio bound / exact M*G per angle bin.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "core"), os.path.join(ROOT, "tests")]


def _scene(n, rough, kind, size, opaque, thin=False, seed=1):
    import test_specular as ts
    scene = ts._pane_scene(1.5)
    if thin:   # the slab's front face alone: its points see the lights behind it
        keep = np.arange(2)
        tris = np.concatenate([np.arange(2), 2 + keep])
        scene.tri_vertices = scene.tri_vertices[tris].copy()
        scene.tri_normals = scene.tri_normals[tris].copy()
        scene.tri_material = scene.tri_material[tris].copy()
    if opaque:
        scene.mat_transmission[1] = 0
        scene.mat_transmission_reflection[1] = 0
        scene.mat_diffuse[1] = 0.5
    else:
        scene.mat_program = ("", ts._rough_glass_program((0.9, 1.0, 0.95), rough))
    rng = np.random.default_rng(seed)
    pos = np.stack([rng.uniform(-1.2, 1.2, n), rng.uniform(1.4, 3.6, n), rng.uniform(0.1, 2.2, n)], 1)
    power = np.float32(rng.uniform(0.5, 1.5, (n, 1)) * np.ones(3) * (40.0 / n))
    if kind == "omni":
        lamp = dict(omni_position=np.float32(pos), omni_intensity=power,
                    omni_spot_axis=np.tile(np.float32([0, 0, -1]), (n, 1)),
                    omni_spot_cos_half=np.full(n, -2, np.float32), omni_spot_blend=np.zeros(n, np.float32))
    else:  # small area lights (oriented points) facing the pane (-y)
        lamp = dict(oriented_position=np.float32(pos), oriented_normal=np.tile(np.float32([0, -1, 0]), (n, 1)),
                    oriented_intensity=power)
    for key, value in lamp.items():
        old = getattr(scene, key)
        setattr(scene, key, np.concatenate([old, value]) if old is not None and len(old) else value)
    scene.width, scene.height = size
    return scene.validate()


def _render(scene, grid=False):
    from lightcuts_core import bounds, cuts
    from lightcuts_core.render import RenderSettings, Renderer
    pairs = [0]
    inner = bounds.error_bound

    def counted(kind, points, point_idx, *a, **k):
        pairs[0] += len(point_idx)
        return inner(kind, points, point_idx, *a, **k)

    cuts._bounds.error_bound = counted
    renderer = Renderer(scene, threads=1)
    try:
        t0 = time.perf_counter()
        res = renderer.render(RenderSettings(reference=False, error=0.02, processes=False, threads=1,
                                             visibility_grid=grid, glossy_samples=4))
        dt = time.perf_counter() - t0
    finally:
        renderer.close()
        cuts._bounds.error_bound = inner
    return res, pairs[0], dt


def scenes(args):
    from lightcuts_core import bounds
    from lightcuts_core import dielectric
    off_peak = bounds._transmission_peak
    # (the glass albedo tables, built once per process: not in the first render's time)
    dielectric.glass_e(np.full(2, 0.3), np.full(2, 0.5), np.array([1.5, 1 / 1.5]))
    for rough in args.rough:
        for n in args.lights:
            for opaque in (False, True):
                if opaque and rough != args.rough[0]:
                    continue
                for at_peak in ((False, True) if args.both and not opaque else (False,)):
                    if at_peak:   # the transmission bound at its peak (no bound off it, as before)
                        bounds._transmission_peak = lambda *a: None
                    try:
                        res, pairs, dt = _render(_scene(n, rough, args.kind, tuple(args.size), opaque, args.thin),
                                                 args.grid)
                    finally:
                        bounds._transmission_peak = off_peak
                    s = res.stats
                    name = ("opaque diffuse pane" if opaque else f"rough glass {rough}") + (
                        " (peak bound)" if at_peak else "")
                    print(f"{name:34s} {args.kind} N={n:5d}: cut_mean {s.cut_mean:7.1f}, shadow rays/pixel "
                          f"{s.shadow_rays_per_pixel:8.1f}, bound pairs/point "
                          f"{pairs / max(s.shading_points, 1):8.1f}, points {s.shading_points}, time {dt:6.2f} s (cuts "
                          f"{s.times.cut_selection:5.2f} + shadow rays {s.times.shadow_rays:5.2f} + shading "
                          f"{s.times.shading:5.2f} s)",
                          flush=True)


def peak(args):
    """bound / exact over tiny boxes at angles off the refraction peak."""
    import test_transmission_lobe as tl
    from lightcuts_core import dielectric
    from lightcuts_core.bounds import upper_bound_mg
    from lightcuts_core.shading import eval_mg, ggx_table
    rng = np.random.default_rng(5)
    bins = [0, 2, 5, 10, 20, 30, 45, 60, 90]
    for side, lo, hi in (("entering", 1.1, 2.4), ("leaving", 1 / 2.4, 1 / 1.1)):
        pts = tl.transmission_points(rng, 20000)
        eta = pts.ggx[:, 1].astype(np.float64)
        keep = np.flatnonzero((eta >= lo) & (eta <= hi) & (ggx_table(pts)[:, 14] >= 1e-3)
                              & (pts.ggx[:, 0] > 0.3 ** 4))
        pts = pts.take(keep)
        nf = -pts.normal.astype(np.float64)
        wo = pts.wo.astype(np.float64)
        pk, ok = dielectric.refract(wo, nf, pts.ggx[:, 1].astype(np.float64))
        keep = np.flatnonzero(ok)
        pts, pk, nf = pts.take(keep), pk[keep], nf[keep]
        p = len(pts)
        # a direction at angle ang off the peak, towards a random azimuth, on the far side
        ang = np.radians(rng.uniform(0, 90, p))
        t = np.cross(pk, rng.normal(size=(p, 3)))
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        d = pk * np.cos(ang)[:, None] + t * np.sin(ang)[:, None]
        dist = 3.0
        c = pts.position.astype(np.float64) + d * dist
        half = np.full((p, 1), 1e-3 * dist)
        bmin, bmax = (c - half).astype(np.float32), (c + half).astype(np.float32)
        bound = upper_bound_mg("omni", pts, np.arange(p), bmin, bmax)[:, 1]
        lights = dict(omni_position=np.float32(c), omni_spot_axis=np.zeros((p, 3), np.float32),
                      omni_spot_cos_half=np.full(p, -2, np.float32), omni_spot_blend=np.zeros(p, np.float32))
        mg = eval_mg("omni", pts, np.arange(p), lights, np.arange(p))[0][:, 1]
        lit = mg > 0
        deg = np.degrees(ang)
        print(f"{side} (eta {lo:.2f}-{hi:.2f}, roughness >= 0.3), bound / exact M*G by angle off the peak:")
        for a, b in zip(bins[:-1], bins[1:]):
            sel = lit & (deg >= a) & (deg < b)
            if sel.sum() < 5:
                continue
            r = bound[sel] / mg[sel]
            print(f"  {a:3d}-{b:3d} deg: median {np.median(r):10.3g}, 90th pct {np.quantile(r, 0.9):10.3g}, "
                  f"min {r.min():7.3g} (pairs {sel.sum()})", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lights", type=int, nargs="+", default=[1000, 4000])
    ap.add_argument("--rough", type=float, nargs="+", default=[0.3])
    ap.add_argument("--kind", choices=("omni", "area"), default="omni")
    ap.add_argument("--size", type=int, nargs=2, default=[96, 72])
    ap.add_argument("--peak", action="store_true")
    ap.add_argument("--thin", action="store_true", help="the pane one face (no back face)")
    ap.add_argument("--grid", action="store_true", help="the visibility grid on")
    ap.add_argument("--both", action="store_true",
                    help="also render the glass with the transmission bound at its peak (as before 2026-12-25)")
    args = ap.parse_args(argv)
    peak(args) if args.peak else scenes(args)


if __name__ == "__main__":
    main()
