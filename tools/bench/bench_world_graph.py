"""The export cost of a world node graph (addon/export/world.py
world_light: the program tabulated into the 1,024 x 512 map) for the
node-graph worlds of tests/data/env_scenes.py, against a uniform world's
(the plain matched scene) for scale; and the Cycles bake of a Multiple
Scattering sky world (addon/bake_world.py, done once per world and cached).

    .venv/bin/python -m tools.bench.bench_world_graph [--repeat R] [--no-bake]

Prints, per world, the best-of-R CPU time (time.thread_time) of
world_light, the worlds interleaved per round (tools/bench/timers.py);
then the wall time of one bake (Cycles' threads: wall clock).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "data"), os.path.join(ROOT, "tests", "addon")]

import bpy  # noqa: E402

import env_scenes  # noqa: E402
from addon.export import world as world_export  # noqa: E402
from tools.bench.timers import best_interleaved  # noqa: E402

KINDS = ("constant_world", "sky_preetham", "gradient", "light_path")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-bake", action="store_true")
    args = ap.parse_args(argv)
    import matched_scenes
    scene = matched_scenes.build_scene("world")
    base = scene.world
    worlds = []
    for kind in KINDS + ("sky_multiple",):
        world = base.copy()
        world.name = f"bench {kind}"
        if kind != "constant_world":
            tree = world.node_tree
            env_scenes._graph_world(kind, tree, next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground"))
        worlds.append(world.name)
    ms_world = worlds.pop()
    fns = [lambda name=name: world_export.world_light(bpy.data.worlds[name]) for name in worlds]
    best = best_interleaved(fns, args.repeat)
    for kind, t in zip(KINDS, best):
        print(f"world_light {kind:15s} {1000 * t:9.1f} ms (best of {args.repeat})")
    if not args.no_bake:
        from addon import bake_world
        scene.world = bpy.data.worlds[ms_world]
        t0 = time.perf_counter()
        image, now, warning = bake_world.bake_world(scene, world_export.GRAPH_MAP_WIDTH)
        t1 = time.perf_counter()
        assert image is not None and now, warning
        assert bake_world.bake_world(scene, world_export.GRAPH_MAP_WIDTH)[1] is False
        t2 = time.perf_counter()
        print(f"bake sky_multiple {world_export.GRAPH_MAP_WIDTH}x{world_export.GRAPH_MAP_WIDTH // 2}: "
              f"{t1 - t0:.2f} s wall (cached: {1000 * (t2 - t1):.1f} ms)")

if __name__ == "__main__":
    main()
