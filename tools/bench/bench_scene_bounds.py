"""Scene.bounds on a large scene: the axis-0 reduction it did before (a
(3T, 3) array reduced 3 floats at a time) against scene._vertex_bounds (a
1-D reduction of every third float per coordinate), and a render's calls
(kept per tri_vertices array: the light forest, the shadow offset, the
degenerate-triangle check).

    .venv/bin/python tools/bench/bench_scene_bounds.py SCENE.npz [--repeat 5] [--render WxH]

Prints the thread CPU seconds of each (best of --repeat, interleaved,
tools/bench/timers.py), whether they agree bit for bit, and with --render
how many times one render (max cut 200, one thread, the defaults otherwise)
computed the bounds and the CPU seconds it spent in them.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))

from lightcuts_core import scene as scene_module  # noqa: E402
from lightcuts_core.scene import load_scene  # noqa: E402
from tools.bench.timers import best_interleaved  # noqa: E402


def axis0_bounds(tri_vertices):
    """The former Scene.bounds: (min (3,), max (3,)) float64."""
    v = tri_vertices.reshape(-1, 3)
    return v.min(0).astype(np.float64), v.max(0).astype(np.float64)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--render", default=None, help="WxH: render once and count the bounds computed")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene)
    tv = scene.tri_vertices
    old, new = axis0_bounds(tv), scene_module._vertex_bounds(tv)
    same = all(np.array_equal(a, b) for a, b in zip(old, new))
    t_old, t_new = best_interleaved([lambda: axis0_bounds(tv), lambda: scene_module._vertex_bounds(tv)],
                                    args.repeat)
    print(f"{scene.n_triangles} triangles: axis-0 reduction {t_old:.3f} s, per coordinate {t_new:.3f} s "
          f"(x{t_old / max(t_new, 1e-9):.1f}); equal: {same}")
    if args.render:
        from lightcuts_core.render import RenderSettings, render
        width, height = (int(x) for x in args.render.lower().split("x"))
        scene.width, scene.height = width, height
        spent = []
        inner = scene_module._vertex_bounds

        def counted(tri_vertices):
            t0 = time.thread_time()
            out = inner(tri_vertices)
            spent.append(time.thread_time() - t0)
            return out
        scene_module._vertex_bounds = counted
        t0 = time.perf_counter()
        render(scene, RenderSettings(max_cut=200, threads=1))
        print(f"render {width}x{height}: {time.perf_counter() - t0:.1f} s, bounds computed {len(spent)} times, "
              f"{sum(spent):.3f} CPU s")


if __name__ == "__main__":
    main()
