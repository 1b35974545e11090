"""Where a ridged normal map's extra shadow rays under block cuts come
from (issue 13's per-hit materials' cost): the benchmark room of
bench_textures (1,000 point lights) with plain nodes and with the normal
map only, Glossy Samples 0 (primary points only: the glossy bounce's
secondary points are cut per point either way), rendered

- with block cuts and with a cut per pixel: the shadow rays per pixel of
  the pixels whose final block has side 1, 2 and 4 (the Block Size pass),
  in both renders, so that a block size's excess over what its pixels ask
  for alone is seen;
- with block cuts whose normal cone's half-angle is scaled by --scales
  (0.5: half, 0: the cone's axis alone). NOT bounds: a diagnostic of what
  any tighter bound of the mapped normals could save at most (a cone of
  half the angle is what two sub-cones per block would give).

    .venv/bin/python tools/bench/bench_normal_cone.py [--width 320 --height 240] [--scales 0.5,0]

Counts are exact (the same every run); no times are printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_textures  # noqa: E402  (the benchmark's scene and materials)

from lightcuts_core import blockcuts, testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402


def render(variant, settings, width, height, cone_scale=None):
    """One render of bench_textures' variant; cone_scale: the blocks'
    normal cones' half-angles times this (a diagnostic, not a bound)."""
    scene = bench_textures.textured(testscenes.room_with_point_lights(1000, width, height),
                                    *bench_textures.VARIANTS[variant])
    original_rows, original_cone = blockcuts._Groups._rows, blockcuts._cone_of

    def rows(self, start, end):
        calls = [0]

        def cone(vectors, starts):
            axis, cos = original_cone(vectors, starts)
            calls[0] += 1
            if calls[0] == 1:  # (_Groups._rows' first cone: the shading normals')
                half = np.arccos(np.clip(cos, -1, 1)) * cone_scale
                cos = np.where(cos > -1, np.cos(half), cos).astype(np.float32)
            return axis, cos
        blockcuts._cone_of = cone
        try:
            return original_rows(self, start, end)
        finally:
            blockcuts._cone_of = original_cone

    renderer = Renderer(scene)
    if cone_scale is not None:
        blockcuts._Groups._rows = rows
    try:
        return renderer.render(settings)
    finally:
        blockcuts._Groups._rows = original_rows
        renderer.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--scales", default="0.5,0")
    args = ap.parse_args(argv)
    blocks = RenderSettings(visibility_grid=False, processes=False, glossy_samples=0)
    per_pixel = dataclasses.replace(blocks, block_cuts=False)
    for variant in ("plain nodes", "normal map only"):
        b = render(variant, blocks, args.width, args.height)
        p = render(variant, per_pixel, args.width, args.height)
        print(f"{variant}: block cuts cut {b.stats.cut_mean:.1f}, rays/px {b.stats.shadow_rays_per_pixel:.1f}; "
              f"a cut per pixel cut {p.stats.cut_mean:.1f}, rays/px {p.stats.shadow_rays_per_pixel:.1f}", flush=True)
        n_pixels = b.block_size.size
        for side in np.unique(b.block_size):
            m = b.block_size == side
            excess = float((b.shadow_rays[m] - p.shadow_rays[m]).sum()) / n_pixels
            print(f"  final block side {side:g}: {int(m.sum()):,} px, rays/px {b.shadow_rays[m].mean():.1f} "
                  f"with blocks, {p.shadow_rays[m].mean():.1f} per pixel (excess {excess:.1f} rays per pixel "
                  f"of the image)", flush=True)
    for scale in (float(s) for s in args.scales.split(",") if s.strip()):
        r = render("normal map only", blocks, args.width, args.height, cone_scale=scale)
        print(f"normal map only, block cuts, normal cones' half-angle x {scale:g} (not a bound): "
              f"cut {r.stats.cut_mean:.1f}, rays/px {r.stats.shadow_rays_per_pixel:.1f}", flush=True)


if __name__ == "__main__":
    main()
