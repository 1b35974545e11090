"""The Voronoi Texture's cost per hit (lightcuts_core.voronoi).

    .venv/bin/python -m tools.bench.bench_voronoi [--points N] [--repeat R]

Prints, per setting, the best-of-R CPU time (time.thread_time: numpy on
one thread) of evaluating the node at N random points, as ms per million
points, the settings interleaved per round (tools/bench/timers.py).
"""

from __future__ import annotations

import argparse

import numpy as np

from lightcuts_core import voronoi as vo
from tools.bench.timers import best_interleaved

# name -> (dimensions, feature, metric, detail)
CASES = {
    "2D F1 Euclidean": (2, vo.F1, vo.EUCLIDEAN, 0.0),
    "3D F1 Euclidean": (3, vo.F1, vo.EUCLIDEAN, 0.0),
    "3D F1 Euclidean, Detail 2": (3, vo.F1, vo.EUCLIDEAN, 2.0),
    "3D F2 Manhattan": (3, vo.F2, vo.MANHATTAN, 0.0),
    "3D Smooth F1": (3, vo.SMOOTH_F1, vo.EUCLIDEAN, 0.0),
    "3D Distance to Edge": (3, vo.DISTANCE_TO_EDGE, vo.EUCLIDEAN, 0.0),
    "3D N-Sphere Radius": (3, vo.N_SPHERE_RADIUS, vo.EUCLIDEAN, 0.0),
    "4D F1 Euclidean": (4, vo.F1, vo.EUCLIDEAN, 0.0),
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(1)
    p = rng.uniform(-3, 3, (args.points, 3)).astype(np.float32)
    w = rng.uniform(-3, 3, args.points).astype(np.float32)
    fns = [lambda c=c: vo.tex_voronoi(p, w, 4.0, c[3], 0.5, 2.0, 1.0, 0.5, 1.0, c[0], c[1], c[2], False)
           for c in CASES.values()]
    best = best_interleaved(fns, args.repeat)
    for name, t in zip(CASES, best):
        print(f"{name:30s} {1e3 * t / args.points * 1e6:8.0f} ms per million points")


if __name__ == "__main__":
    main()
