"""What one refined cut node costs in the visibility grid's build rays:
the figure behind visgrid_frame.NODE_COST_IN_RAYS, per scene.

    python -m tools.bench.node_cost [--scenes partitions room conference interior] [--cells 40] [--repeat 2]

For each scene (first_render's SCENES): a plain render (grid off, one
thread, no worker process: its CPU is this process's) gives CPU seconds
per cut node, CPU / (shading points x mean cut per point); a build of
--cells random cells holding the frame's shading points
(VisibilityGrid.build(cells=...), the adaptive grid's build) gives CPU
seconds per build ray, CPU / rays. The two alternate --repeat times (the
best of each kept: the load of a shared machine only adds); printed: both
and their ratio, the node's cost in build rays.
"""

from __future__ import annotations

import argparse
import os
import sys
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
        settings = RenderSettings(threads=1, processes=False, visibility_grid=False)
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
        node_s, ray_s, cut, rays = [], [], 0.0, 0
        for _ in range(args.repeat):
            c0 = time.process_time()
            out = renderer.render(settings)
            cpu = time.process_time() - c0
            cut = float(out.stats.cut_mean)
            node_s.append(cpu / (out.stats.shading_points * cut))
            c0 = time.process_time()
            grid = VisibilityGrid.build(scene, renderer.forest, renderer.tracer, cells=pick)
            cpu = time.process_time() - c0
            rays = int(grid.stats["rays"])
            ray_s.append(cpu / max(rays, 1))
        n, r = min(node_s), min(ray_s)
        print(f"{name:18s} | plain: {out.stats.shading_points:,} points, cut {cut:.1f}, {n * 1e6:.2f} us per node | "
              f"build of {pick.size} cells: {rays:,} rays, {r * 1e6:.2f} us per ray | node = {n / r:.2f} rays",
              flush=True)
        renderer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
