"""The visibility grid's preprocess (lightcuts_core.visgrid): its time, rays
and invisible fraction per scene and depth, and how often a marked pair is
wrongly invisible (visgrid.false_invisible_rate).

    python -m tools.bench.visgrid [--max-depth 5 6] [--scenes partition room mixed conference]
"""

from __future__ import annotations

import argparse

from lightcuts_core import testscenes
from lightcuts_core.lightforest import LightForest
from lightcuts_core.raytrace import Tracer
from lightcuts_core.visgrid import DEFAULT_PARAMS, VisibilityGrid, false_invisible_rate
from tools.bench import objscene


def main():
    ap = argparse.ArgumentParser(description="visibility-grid preprocess: times and invisible fractions")
    ap.add_argument("--max-depth", type=int, nargs="*", default=[DEFAULT_PARAMS["max_depth"]])
    ap.add_argument("--max-cells", type=int, default=DEFAULT_PARAMS["max_cells"])
    ap.add_argument("--points", type=int, default=DEFAULT_PARAMS["points_per_cell"])
    ap.add_argument("--lights", type=int, default=DEFAULT_PARAMS["lights_per_node"])
    ap.add_argument("--check", type=int, default=4000, help="marked pairs to verify (0: none)")
    ap.add_argument("--check-points", type=int, default=128, help="fresh points per verified pair")
    ap.add_argument("--check-lights", type=int, default=16, help="lights per verified pair")
    ap.add_argument("--scenes", nargs="*", default=["partition", "room", "conference"])
    args = ap.parse_args()
    makers = {
        "partition": ("partition_room(2000)", lambda: testscenes.partition_room(2000)),
        "room": ("room_with_point_lights(1000)", lambda: testscenes.room_with_point_lights(1000)),
        "mixed": ("room_with_mixed_lights()", lambda: testscenes.room_with_mixed_lights()),
        "conference": ("conference_scene(n_lights=4000)", lambda: objscene.conference_scene(n_lights=4000)),
    }
    for name in args.scenes:
        label, make = makers[name]
        scene = make()
        forest = LightForest.build(scene)
        tracer = Tracer(scene.tri_vertices)
        for depth in args.max_depth:
            grid = VisibilityGrid.build(scene, forest, tracer, max_depth=depth, max_cells=args.max_cells,
                                        points_per_cell=args.points, lights_per_node=args.lights)
            s = grid.stats
            line = (f"{label}: depth {depth} res {tuple(int(r) for r in grid.resolution)} "
                    f"cells {s['cells']} tested {s['tested_nodes']} | {s['seconds']:.2f} s "
                    f"({s['sample_seconds']:.2f} s samples) {s['rays'] / 1e6:.2f} Mrays | invisible "
                    f"{s['invisible_fraction']:.1%} of {s['pairs']} pairs")
            if args.check:
                chk = false_invisible_rate(grid, scene, forest, tracer, n_pairs=args.check,
                                           points=args.check_points, lights=args.check_lights)
                line += (f" | false-invisible {chk['false']}/{chk['checked']} = {chk['rate']:.3%} of pairs, "
                         f"{chk['point_rate']:.4%} of (pair, point)")
            print(line, flush=True)
        tracer.close()


if __name__ == "__main__":
    main()
