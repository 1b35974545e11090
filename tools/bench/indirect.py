"""Benchmark: indirect light (VPLs) against direct light only, and Lightcuts
with VPLs against the exact many-light reference.

    python -m tools.bench.indirect [--scenes conference cornell]
                                            [--width 640 --height 480]
                                            [--ref-pixels 2048] [--error 0.02]

Per scene, in one run: Lightcuts with the direct lights only, then with
indirect light (the auto VPL budget: 8 x the direct lights, at least 4,096;
4 diffuse bounces; clamp at 2% of the diagonal), then the exact reference of
the indirect render (every light and every VPL, one shadow ray each) on a
fixed, seeded pixel subset, its time scaled to the whole image (said on the
line). Printed: cut mean and max, shadow rays per pixel, time, the ratios of
indirect to direct (De Bodt & Dutre 2008 measured about 2x for both at 8x the lights),
VPL count and generation time, the share of the indirect light the clamp
removes, and the error percentiles against the reference.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from lightcuts_core import testscenes
from tools.bench.core import pixel_subset
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.shading import LUMINANCE64

SCENES = ("conference", "cornell")


def build(name: str, width: int, height: int):
    if name == "conference":
        from tools.bench.objscene import conference_scene
        return conference_scene(n_lights=4000, width=width, height=height)
    if name == "cornell":
        return testscenes.cornell_box(256, width, height)
    raise ValueError(f"unknown scene {name!r}: expected one of {SCENES}")


def run(scenes, width, height, ref_pixels, error, out=sys.stdout):
    print(f"# indirect light benchmark at {width}x{height}, error {error}; times in seconds "
          f"(wall); 'ref' is the exact reference of the indirect render", file=out)
    for name in scenes:
        scene = build(name, width, height)
        renderer = Renderer(scene)
        t0 = time.perf_counter()
        direct = renderer.render(RenderSettings(error=error))
        t_direct = time.perf_counter() - t0
        gi_settings = RenderSettings(error=error, indirect=True)
        t0 = time.perf_counter()
        gi = renderer.render(gi_settings)
        t_gi = time.perf_counter() - t0  # VPL tracing and the VPL tree included
        subset = pixel_subset(width, height, ref_pixels)
        t0 = time.perf_counter()
        ref = renderer.render(RenderSettings(reference=True, indirect=True), pixels=subset)
        t_ref = (time.perf_counter() - t0) * width * height / len(subset)
        xs, ys = subset[:, 0], subset[:, 1]
        y_lc, y_ref = gi.radiance[ys, xs] @ LUMINANCE64, ref.radiance[ys, xs] @ LUMINANCE64
        lit = y_ref > 1e-3 * np.median(y_ref[y_ref > 0])
        rel = np.abs(y_lc - y_ref)[lit] / y_ref[lit]
        d, g = direct.stats, gi.stats
        share = float((gi.indirect @ LUMINANCE64).sum() / max((gi.radiance @ LUMINANCE64).sum(), 1e-30))
        print(f"{name}: {d.lights} direct lights + {g.vpls} VPLs ({g.indirect_bounces} bounces, "
              f"traced in {g.times.vpl_generation:.2f} s; clamp {g.vpl_clamp:.3g} m removes "
              f"{100 * g.vpl_clamped_energy:.2f}% of the indirect light; indirect = {100 * share:.1f}% "
              f"of the image)", file=out)
        print(f"  direct only : cut mean {d.cut_mean:6.1f} max {d.cut_max:4d} | "
              f"{d.shadow_rays_per_pixel:6.1f} rays/px | {t_direct:7.1f} s", file=out)
        print(f"  + indirect  : cut mean {g.cut_mean:6.1f} max {g.cut_max:4d} | "
              f"{g.shadow_rays_per_pixel:6.1f} rays/px | {t_gi:7.1f} s | lights x{g.lights / d.lights:.1f}, "
              f"cut x{g.cut_mean / d.cut_mean:.2f}, time x{t_gi / t_direct:.2f}", file=out)
        print(f"  reference   : {t_ref:9.1f} s (on {len(subset)} pixels, time scaled "
              f"x{width * height / len(subset):.1f}) | speedup {t_ref / t_gi:.1f}x | error vs reference: "
              f"mean {100 * rel.mean():.2f}% p99 {100 * np.percentile(rel, 99):.2f}% "
              f"p99.9 {100 * np.percentile(rel, 99.9):.2f}%", file=out, flush=True)
        renderer.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--ref-pixels", type=int, default=2048)
    ap.add_argument("--error", type=float, default=0.02)
    args = ap.parse_args(argv)
    run(args.scenes, args.width, args.height, args.ref_pixels, args.error)
    return 0


if __name__ == "__main__":
    sys.exit(main())
