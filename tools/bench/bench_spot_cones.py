"""The omni nodes' cones of spot axes (lighttree.node_spot_cones,
bounds._spot_factor_ub) on a room of downlight spots: cut size, shadow
rays per pixel, wall and CPU time, with the cones and without them (the
bound's spot factor taken as <= 1, as before), and the error against the
exact reference of each.

The scene: testscenes.room_with_point_lights(--lights) with every light a
spot pointing down (axes within 20 degrees of -z), spot size 30..60 degrees
(half-angles 15..30), blend 0.15 (Blender's default), as
tests/core/test_spot_cones.spot_room. Renders in this process, one thread,
error 2%, no visibility grid (the bounds alone); plain cuts (a cut per
pixel) and block cuts (the default), each with and without the cones,
interleaved round by round (tools/bench/timers.best_interleaved), wall and
CPU the least of --repeat rounds.

    .venv/bin/python tools/bench/bench_spot_cones.py [--lights 1000] [--size 160x120] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "core"))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402
from lightcuts_core.shading import LUMINANCE  # noqa: E402
from test_spot_cones import spot_room  # noqa: E402
from timers import best_interleaved  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lights", type=int, default=1000)
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    scene = spot_room(args.lights, w, h)
    with_cones = Renderer(scene)
    without = Renderer(scene, forest=_without_cones(with_cones.forest))
    variants = {("plain", True): with_cones, ("plain", False): without,
                ("block", True): with_cones, ("block", False): without}
    results, cpu = {}, {}
    try:
        t0 = time.perf_counter()
        ref = with_cones.render(RenderSettings(reference=True, processes=False, threads=1)).radiance @ LUMINANCE
        t_ref = time.perf_counter() - t0

        def run(key):
            mode, _ = key
            c0 = time.process_time()
            res = variants[key].render(RenderSettings(error=0.02, block_cuts=mode == "block", visibility_grid=False,
                                                      processes=False, threads=1))
            cpu.setdefault(key, []).append(time.process_time() - c0)
            results[key] = res

        keys = list(variants)
        for key in keys:
            run(key)                                   # (warm-up: the forest's tables)
        cpu.clear()
        wall = best_interleaved([lambda k=k: run(k) for k in keys], max(args.repeat, 1), clock=time.perf_counter)
    finally:
        with_cones.close()
        without.close()
    lit = ref > 1e-3 * ref.max()
    print(f"spot room: {args.lights} downlight spots (30-60 deg, blend 0.15), {w}x{h}, error 2%, no grid, "
          f"one thread; exact reference {t_ref:.1f} s; wall / CPU the least of {max(args.repeat, 1)} "
          f"interleaved rounds")
    for i, key in enumerate(keys):
        res = results[key]
        y = res.radiance @ LUMINANCE
        err = np.abs(y - ref) / np.maximum(ref, 1e-12)
        print(f"{key[0]:5s} cuts, {'with' if key[1] else 'without'} cones: wall {wall[i]:.3f} s, "
              f"CPU {min(cpu[key]):.3f} s, mean cut {res.cut_size.mean():.1f}, "
              f"shadow rays/px {res.shadow_rays.mean():.1f}, lit px mean |rel err| {100 * err[lit].mean():.3f}%, "
              f"p99 {100 * np.percentile(err[lit], 99):.3f}%, max {100 * err[lit].max():.3f}%")


def _without_cones(forest):
    """A copy of the forest without its spot cones: the omni bound's spot
    factor taken as <= 1 (the bound before the cones)."""
    import dataclasses
    out = dataclasses.replace(forest)
    out.spot_cone = None
    return out


if __name__ == "__main__":
    main()
