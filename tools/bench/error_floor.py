"""The threshold's absolute floor (lightcuts_core/error_floor.py): cut, time and
error against the exact reference with and without it.

    python -m tools.bench.error_floor [--scenes room conference partitions]
                                      [--floors 0 1e-4 3e-4 1e-3 3e-3 1e-2] [--ref-pixels 6000]
                                      [--width 320 --height 240] [--per-pixel]

For every scene and floor (a fraction of the frame's white, 0 = off), one
render per row with the engine's defaults otherwise (block cuts; the
visibility grid off, so that only the floor changes; --per-pixel: a cut per
pixel instead of block cuts), in one run: the mean cut, the share of pixels
whose cut is full (max cut), wall and CPU seconds (this process and the
worker processes), and against the exact reference on a fixed random subset
of pixels (every light, every shadow ray):

- relative error (mean, p99, max) on the pixels at or above the floor (the
  pixels that keep Walter's guarantee) and how many of them exceed 2x the
  error threshold;
- the absolute error of the pixels below the floor, as a fraction of the
  frame's white;
- what a display shows: both images tone-mapped to 8-bit sRGB with the
  reference's automatic exposure (output.tonemap / auto_exposure, as the core
  writes its PNG): the largest difference in code values and the pixels
  that differ by more than one code.

The load average is printed first; compare rows of one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from lightcuts_core import testscenes
from lightcuts_core.output import auto_exposure, tonemap
from lightcuts_core.render import Renderer, RenderSettings

LUM = np.array([0.2126, 0.7152, 0.0722])


def _conference(width, height):
    try:
        from tools.bench.objscene import conference_scene
    except ImportError:
        from lightcuts_core.objscene import conference_scene
    return conference_scene(n_lights=4000, width=width, height=height)


SCENES = {
    "room": lambda w, h: testscenes.room_with_point_lights(4000, w, h),
    "conference": _conference,
    "partitions": lambda w, h: testscenes.partition_room(2000, w, h),
    "area": lambda w, h: testscenes.room_with_area_lights(4000, w, h),
}


def run(names, floors, ref_pixels, width, height, per_pixel=False, out=sys.stdout):
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"# error floor at {width}x{height}, error 0.02, max cut 1000, {'per-pixel' if per_pixel else 'block'} "
          f"cuts, visibility grid off; reference on {ref_pixels} random pixels; load average "
          f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores", file=out, flush=True)
    rng = np.random.default_rng(2005)
    for name in names:
        scene = SCENES[name](width, height)
        renderer = Renderer(scene)
        flat = np.sort(rng.choice(width * height, min(ref_pixels, width * height), replace=False))
        pixels = np.stack([flat % width, flat // width], 1)
        xs, ys = pixels[:, 0], pixels[:, 1]
        t0 = time.perf_counter()
        ref = renderer.render(RenderSettings(reference=True), pixels=pixels)
        t_ref = time.perf_counter() - t0
        ref_rgb = ref.radiance[ys, xs]
        lum_ref = ref_rgb @ LUM
        hit = ref.alpha[ys, xs] > 0
        exposure = auto_exposure(ref_rgb[None])
        print(f"{name}: {scene.n_lights} lights; reference {t_ref:.1f} s; {hit.sum()} of the subset's pixels "
              f"hit; exposure {exposure:+.2f}", file=out, flush=True)
        renderer.render(RenderSettings(visibility_grid=False, tile_size=16), pixels=pixels[:64])  # (warm-up)
        base = None
        for floor in floors:
            settings = RenderSettings(visibility_grid=False, error_floor=floor, block_cuts=not per_pixel)
            t0, c0 = time.perf_counter(), time.process_time()
            res = renderer.render(settings)
            wall = time.perf_counter() - t0
            cpu = time.process_time() - c0 + res.stats.worker_cpu_seconds
            s = res.stats
            full = (res.cut_size[res.alpha > 0] >= settings.max_cut).mean()
            lum = res.radiance[ys, xs] @ LUM
            floor_lum = s.error_floor_luminance
            white = s.frame_white
            above = hit & (lum_ref >= floor_lum) & (lum_ref > 0)
            below = hit & ~above
            rel = np.abs(lum - lum_ref)[above] / lum_ref[above]
            abs_below = np.abs(lum - lum_ref)[below]
            # what the display shows, with the reference's exposure
            d = np.abs(tonemap(res.radiance[ys, xs][None], exposure).astype(int)
                       - tonemap(ref_rgb[None], exposure).astype(int)).max(axis=-1)[0]
            if base is None:
                base = (s.cut_mean, wall, cpu)
            white_text = f"{floor_lum / white:.0e} of white" if white > 0 else "off"
            print(f"  floor {floor:<7g} ({white_text:>12s}) | cut {s.cut_mean:6.1f} "
                  f"({100 * (s.cut_mean / base[0] - 1):+4.0f}%) full {100 * full:4.1f}% | wall {wall:6.2f} s "
                  f"({100 * (wall / base[1] - 1):+4.0f}%) cpu {cpu:6.2f} s ({100 * (cpu / base[2] - 1):+4.0f}%) | "
                  f"above floor {above.sum()} px: rel err mean {100 * rel.mean():.2f}% p99 "
                  f"{100 * np.percentile(rel, 99):.2f}% max {100 * rel.max():.1f}%, >4% {int((rel > 0.04).sum())} | "
                  f"below {below.sum()} px: abs err max "
                  f"{(abs_below.max() / white if white > 0 and abs_below.size else 0):.1e} white | "
                  f"display: max {int(d.max())} codes, >1 code {int((d > 1).sum())} px",
                  file=out, flush=True)
        renderer.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.error_floor", description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", nargs="+", default=["room", "conference", "partitions"], choices=list(SCENES))
    parser.add_argument("--floors", nargs="+", type=float, default=[0, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2])
    parser.add_argument("--ref-pixels", type=int, default=6000)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--per-pixel", action="store_true", help="a cut per pixel instead of block cuts")
    args = parser.parse_args(argv)
    run(args.scenes, args.floors, args.ref_pixels, args.width, args.height, args.per_pixel)
    return 0


if __name__ == "__main__":
    sys.exit(main())
