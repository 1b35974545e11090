"""Cost of a shadow catcher (lightcuts_core/shadow_catcher.py): the
furnished room of 1,000 point lights with its floor a catcher (its points
shaded twice: with every shadow and with the catchers' only) against the
same room without one.

    .venv/bin/python tools/bench/bench_shadow_catcher.py [--lights 1000] [--width 160] [--height 120]

Prints, for each configuration, the render's seconds (wall and its shading
phases), the shading points and the catcher's share of them, the mean cut
size and shadow rays per pixel (error 0.02, block cuts, no visibility
grid: the catcher's second pass runs without it, so both run without).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from lightcuts_core import lightsets, testscenes
from lightcuts_core.render import Renderer, RenderSettings


def with_catcher(scene, catcher: bool):
    floor = scene.tri_material == testscenes._MAT["floor"]
    obj = np.where(floor, 0, 1).astype(np.int32)
    vis = np.array([3 | (lightsets.OBJECT_CATCHER if catcher else 0), 3], np.int32)
    return dataclasses.replace(scene, tri_object=obj, object_names=("floor", "rest"),
                               object_pass_index=np.zeros(2, np.int32), object_visibility=vis).validate()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lights", type=int, default=1000)
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args(argv)
    base = testscenes.room_with_point_lights(args.lights, args.width, args.height)
    settings = RenderSettings(visibility_grid=False, threads=args.threads)
    rows = []
    for name, catcher in (("plain", False), ("floor catcher", True)):
        scene = with_catcher(base, catcher)
        renderer = Renderer(scene, threads=args.threads)
        try:
            renderer.render(settings)                     # (warm: workers started, caches built)
            t0 = time.perf_counter()
            res = renderer.render(settings)
            wall = time.perf_counter() - t0
        finally:
            renderer.close()
        share = float(res.shadow_catcher.coverage.mean()) if res.shadow_catcher is not None else 0.0
        rows.append((name, wall, res.stats.times.shading, res.stats.shading_points, share,
                     res.stats.cut_mean, res.stats.shadow_rays_per_pixel))
    print(f"{args.width}x{args.height}, {args.lights} point lights, error 0.02, block cuts, no grid")
    print("| configuration | wall s | shading phase s | shading points | catcher share | cut mean | shadow rays/px |")
    print("|---|---|---|---|---|---|---|")
    for name, wall, shading, points, share, cut, rays in rows:
        print(f"| {name} | {wall:.2f} | {shading:.2f} | {points} | {100 * share:.1f}% | {cut:.1f} | {rays:.1f} |")
    print(f"catcher / plain wall time: x{rows[1][1] / rows[0][1]:.2f}")


if __name__ == "__main__":
    main()
