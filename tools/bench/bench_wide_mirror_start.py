"""Whether GGX blocks with a wide mirror cone should start as single points
(blockcuts.WIDE_MIRROR_START, issue 13): bench_textures' room (plain nodes,
normal map only) rendered with block cuts, the start off (None) and on
(--width-fraction; the module's default is off), interleaved in this process,
one tile thread, visibility grid off; prints per render and setting the
process CPU (min and all of --repeat), the mean cut size, the pairs the
single-point bounds (bounds.error_bound) and the block bounds
(blockcuts.group_upper_bound_mg) were asked for, and the largest relative
difference of the two images.

    .venv/bin/python tools/bench/bench_wide_mirror_start.py [--repeat 5] [--size 320x240] [--width-fraction 0.35]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_textures  # noqa: E402  (the benchmark's scene and materials)

from lightcuts_core import blockcuts, bounds, testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402


def counting(module, name, counter, arg):
    original = getattr(module, name)

    def wrapped(*args, **kw):
        counter[name] += np.shape(args[arg])[0]
        return original(*args, **kw)
    return original, wrapped


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--width-fraction", type=float, default=0.35)
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    settings = RenderSettings(visibility_grid=False, processes=False, threads=1)
    renderers = {}
    for variant, name in (("c", "plain nodes"), ("n", "normal map only")):
        textures, normal_map = {"c": (False, False), "n": (False, True)}[variant]
        scene = bench_textures.textured(testscenes.room_with_point_lights(1000, width, height), textures, normal_map)
        renderers[name] = Renderer(scene)
    modes = (("off", None), ("on", args.width_fraction))
    cpu = {(r, m): [] for r in renderers for m, _ in modes}
    info = {}
    saved = blockcuts.WIDE_MIRROR_START
    try:
        for rep in range(args.repeat):
            for name, renderer in renderers.items():
                for mode, value in (modes if rep % 2 == 0 else modes[::-1]):
                    blockcuts.WIDE_MIRROR_START = value
                    counter = {"error_bound": 0, "group_upper_bound_mg": 0}
                    patches = []
                    if rep == 0:
                        for module, fn, arg in ((bounds, "error_bound", 4), (blockcuts, "group_upper_bound_mg", 1)):
                            original, wrapped = counting(module, fn, counter, arg)
                            setattr(module, fn, wrapped)
                            patches.append((module, fn, original))
                    t0 = time.process_time()
                    try:
                        result = renderer.render(settings)
                    finally:
                        for module, fn, original in patches:
                            setattr(module, fn, original)
                    cpu[name, mode].append(time.process_time() - t0)
                    if rep == 0:
                        info[name, mode] = (result.radiance, float(result.cut_size.mean()), dict(counter))
    finally:
        blockcuts.WIDE_MIRROR_START = saved
        for r in renderers.values():
            r.close()
    print(f"load {os.getloadavg()[0]:.1f}; start on = WIDE_MIRROR_START {args.width_fraction}")
    for name in renderers:
        off, on = info[name, "off"], info[name, "on"]
        rel = np.abs(on[0] - off[0]).max() / max(off[0].max(), 1e-30)
        for mode in ("off", "on"):
            _, cut, counts = info[name, mode]
            times = ", ".join(f"{t:.2f}" for t in cpu[name, mode])
            print(f"{name}, start {mode}: CPU min {min(cpu[name, mode]):.2f} s ({times}); cut {cut:.1f}; "
                  f"single-point bound pairs {counts['error_bound']:,}, block bound pairs "
                  f"{counts['group_upper_bound_mg']:,}")
        print(f"{name}: max |on - off| / max {rel:.2e}")


if __name__ == "__main__":
    main()
