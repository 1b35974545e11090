"""What one refined cut node costs in the visibility grid's build rays:
the figure behind visgrid_frame.NODE_COST_IN_RAYS, per scene.

    python -m tools.bench.node_cost [--scenes partitions room conference interior] [--cells 40] [--repeat 2]

For each scene (first_render's SCENES), every render in one thread, no
worker process (its CPU is this process's):

- average: a plain render (grid off) gives CPU seconds per cut node,
  CPU / (shading points x mean cut per point);
- marginal (the way the constant is used: the grid's saving is the cut
  nodes it removes times the constant): the same frame rendered plain and
  with the whole grid (built once, untimed, then loaded from its cache),
  CPU seconds saved per cut node removed,
  (CPU_plain - CPU_grid) / (points x (cut_plain - cut_grid));
- a build of --cells random cells holding the frame's shading points
  (VisibilityGrid.build(cells=...), the adaptive grid's build) gives CPU
  seconds per build ray, CPU / rays.

The three alternate --repeat times (the best of each kept: the load of a
shared machine only adds); printed: each and the node's cost in build
rays, average and marginal.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.visgrid import VisibilityGrid, cell_counts, grid_geometry
from tools.bench.first_render import SCENES


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.node_cost", description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", nargs="+", default=["partitions", "room", "conference"], choices=list(SCENES))
    parser.add_argument("--cells", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    load = os.getloadavg()
    print(f"# node cost: load average {load[0]:.1f} on {os.cpu_count()} cores; process CPU seconds, "
          f"best of {args.repeat} alternating runs", flush=True)
    for name in args.scenes:
        scene = SCENES[name]()
        renderer = Renderer(scene, threads=1)
        plain_settings = RenderSettings(threads=1, processes=False, visibility_grid=False)
        grid_settings = RenderSettings(threads=1, processes=False, visibility_grid_adaptive=False,
                                       visibility_cache_dir=tempfile.mkdtemp(prefix="lightcuts-node-cost-"))
        captured = {}
        real = renderer.frame_visibility

        def capture(setup, points, xy, s, cancel=None):
            captured["position"] = np.array(points.position)
            raise KeyboardInterrupt     # (the frame's shading points only)
        renderer.frame_visibility = capture
        try:
            renderer.render(RenderSettings(threads=1, processes=False))
        except KeyboardInterrupt:
            pass
        renderer.frame_visibility = real
        lo, cs, res = grid_geometry(scene)
        needed, _ = cell_counts(captured["position"], lo, cs, res)
        pick = np.sort(np.random.default_rng(0).choice(needed, min(args.cells, needed.size), replace=False))
        renderer.render(grid_settings)          # (untimed: the whole grid built into its cache)
        node_s, plain_s, grid_s, ray_s, rays = [], [], [], [], 0
        for _ in range(args.repeat):
            c0 = time.process_time()
            plain = renderer.render(plain_settings)
            cpu = time.process_time() - c0
            plain_s.append(cpu)
            node_s.append(cpu / (plain.stats.shading_points * float(plain.stats.cut_mean)))
            c0 = time.process_time()
            with_grid = renderer.render(grid_settings)
            grid_s.append(time.process_time() - c0)
            c0 = time.process_time()
            grid = VisibilityGrid.build(scene, renderer.forest, renderer.tracer, cells=pick)
            cpu = time.process_time() - c0
            rays = int(grid.stats["rays"])
            ray_s.append(cpu / max(rays, 1))
        n, r = min(node_s), min(ray_s)
        cut_p, cut_g = float(plain.stats.cut_mean), float(with_grid.stats.cut_mean)
        removed = plain.stats.shading_points * (cut_p - cut_g)          # cut nodes the grid removes
        # marginal cost of a node = (CPU_plain - CPU_grid) / nodes removed
        m = (min(plain_s) - min(grid_s)) / removed if removed > 0 else float("nan")
        print(f"{name:18s} | plain: {plain.stats.shading_points:,} points, cut {cut_p:.1f}, {min(plain_s):.2f} s, "
              f"{n * 1e6:.2f} us per node | whole grid: cut {cut_g:.1f}, {min(grid_s):.2f} s, "
              f"{m * 1e6:.2f} us per removed node | build of {pick.size} cells: {rays:,} rays, {r * 1e6:.2f} us per ray "
              f"| node = {n / r:.2f} rays (average), {m / r:.2f} rays (marginal)", flush=True)
        renderer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
