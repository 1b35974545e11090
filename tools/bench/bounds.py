"""Micro-benchmark of the cut-refinement hot paths:

    python -m tools.bench.bounds [--repeat N]

1. ``shading.eval_mg`` and ``bounds.upper_bound_mg`` (node arrays gathered
   beforehand) and the caller's ``cuts.error_bounds`` (gathers
   included), in ns per (shading point, node) pair, per light kind, at
   R = 16k and 65k pairs: shading points of the mixed-lights room (camera
   hits, so a realistic share of glossy points), point indices sorted as in
   the refinement wavefront, random internal nodes of the kind.
2. ``lightcuts.refine_cuts`` on 8,192 shading points of
   ``testscenes.room_with_point_lights(4000, 128, 96)`` at error 0.02, in ns
   per node of the final cuts, with the phase split.

Timings are the best of ``--repeat`` runs (the machine may be shared).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lightcuts_core import bounds, cuts, shading, testscenes
from lightcuts_core.camera import generate_rays
from lightcuts_core.scene import LIGHT_KINDS
from lightcuts_core.lightcuts import refine_cuts
from lightcuts_core.render import Renderer, shading_points
from lightcuts_core.timing import PhaseTimer
from tools.bench.timers import best_of


def camera_points(renderer: Renderer, max_points: int | None = None) -> shading.ShadingPoints:
    """ShadingPoints of one camera ray through the centre of each pixel."""
    sc = renderer.scene
    ys, xs = np.divmod(np.arange(sc.width * sc.height), sc.width)
    origin, direction = generate_rays(sc, xs + 0.5, ys + 0.5)
    origin = origin + direction * np.float32(sc.clip_start)
    hits = renderer.tracer.intersect(origin, direction)
    _, points = shading_points(sc, renderer.tri_normal_geo, origin, direction, hits)
    if max_points is not None and len(points) > max_points:
        points = points.take(np.arange(max_points))
    return points


def bench_pairs(repeat: int, sizes=(16384, 65536), seed: int = 0) -> None:
    scene = testscenes.room_with_mixed_lights(n_omni=2000, n_oriented=2000, n_sun=64, n_sky=512,
                                              width=128, height=96)
    renderer = Renderer(scene, threads=1)
    forest = renderer.forest
    points = camera_points(renderer)
    rng = np.random.default_rng(seed)
    timer = PhaseTimer()
    print(f"pairs: {len(points)} shading points of room_with_mixed_lights (128x96, "
          f"{100 * points.glossy.mean():.0f}% glossy), random internal nodes")
    print(f"{'kind':12s} {'R':>6s} {'eval_mg':>9s} {'upper_bound_mg':>15s} {'_error_bounds':>14s}"
          "   (ns per pair)")
    for k, kind in enumerate(LIGHT_KINDS):
        candidates = np.flatnonzero((forest.kind == k) & ~forest.leaf)
        if candidates.size == 0:
            continue
        for r in sizes:
            pt = np.sort(rng.integers(0, len(points), r)).astype(np.int32)
            nd = rng.choice(candidates, r).astype(np.int32)
            light = forest.rep[nd]
            bmin, bmax = forest.bbox_min[nd], forest.bbox_max[nd]
            axis, cos = forest.cone_axis[nd], forest.cone_cos[nd]
            cuts.error_bounds(forest, points, pt, nd, timer)   # warm the caches
            t_eval = best_of(lambda: shading.eval_mg(kind, points, pt, scene, light), repeat, time.perf_counter)
            t_ub = best_of(lambda: bounds.upper_bound_mg(kind, points, pt, bmin, bmax, axis, cos),
                           repeat, time.perf_counter)
            t_err = best_of(lambda: cuts.error_bounds(forest, points, pt, nd, timer), repeat, time.perf_counter)
            print(f"{kind:12s} {r:6d} {t_eval / r * 1e9:9.0f} {t_ub / r * 1e9:15.0f} "
                  f"{t_err / r * 1e9:14.0f}")
    renderer.close()


def bench_refine(repeat: int, n_points: int = 8192) -> None:
    scene = testscenes.room_with_point_lights(4000, 128, 96)
    renderer = Renderer(scene, threads=1)
    points = camera_points(renderer, n_points)
    best, best_res, best_wall = np.inf, None, None
    for _ in range(max(1, repeat)):
        # a fresh copy: no cached frames from the previous run
        sub = points.take(np.arange(len(points)))
        t0 = time.perf_counter()
        res = refine_cuts(sub, renderer.forest, scene, renderer.tracer, 0.02, 1000,
                          renderer.offset_scale)
        wall = time.perf_counter() - t0
        if wall < best:
            best, best_res = wall, res
    nodes = int(best_res.cut_size.sum())
    phases = ", ".join(f"{k} {v / nodes * 1e9:.0f}" for k, v in sorted(best_res.stats.times.as_dict().items()) if v)
    print(f"refine_cuts: {len(points)} points of room_with_point_lights(4000, 128, 96), error 0.02: "
          f"cut mean {best_res.cut_size.mean():.1f}, {nodes} cut nodes, "
          f"{best * 1e3:.0f} ms = {best / nodes * 1e9:.0f} ns per cut node ({phases})")
    renderer.close()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="best of N runs (default 5)")
    parser.add_argument("--skip-pairs", action="store_true")
    parser.add_argument("--skip-refine", action="store_true")
    args = parser.parse_args(argv)
    if not args.skip_pairs:
        bench_pairs(args.repeat)
    if not args.skip_refine:
        bench_refine(max(1, args.repeat // 2))


if __name__ == "__main__":
    main()
