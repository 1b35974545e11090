"""The Gabor Texture's cost per hit (lightcuts_core.gabor).

    .venv/bin/python -m tools.bench.bench_gabor [--points N] [--repeat R]

Prints, per setting, the best-of-R CPU time (time.thread_time: numpy on
one thread) of evaluating the node at N points, as seconds per million
points, the settings interleaved per round (tools/bench/timers.py). Two
point sets: random points in [-3, 3]^3 (every point of a block in cells of
its own: the cells' hashes shared by no other point) and the hits of a
camera on a 4 x 3 m floor (a grid of points in camera order: neighbours
share cells, as on a surface).
"""

from __future__ import annotations

import argparse

import numpy as np

from lightcuts_core import gabor
from tools.bench.timers import best_interleaved


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    n = args.points
    random = np.random.default_rng(1).uniform(-3, 3, (n, 3)).astype(np.float32)
    w = int(np.sqrt(n * 4 / 3))
    u, v = np.meshgrid(np.linspace(-2, 2, w), np.linspace(-1.5, 1.5, n // w + 1))
    floor = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)[:n].astype(np.float32)
    o3 = (np.sqrt(2), np.sqrt(2), 0.0)
    cases = {
        "2D, random points": lambda: gabor.tex_gabor(random, 5.0, 2.0, 1.0, np.pi / 4, o3, 2),
        "3D, random points": lambda: gabor.tex_gabor(random, 5.0, 2.0, 1.0, np.pi / 4, o3, 3),
        "2D, floor": lambda: gabor.tex_gabor(floor, 5.0, 2.0, 1.0, np.pi / 4, o3, 2),
        "3D, floor": lambda: gabor.tex_gabor(floor, 5.0, 2.0, 1.0, np.pi / 4, o3, 3),
        "3D isotropic, floor": lambda: gabor.tex_gabor(floor, 5.0, 2.0, 0.0, np.pi / 4, o3, 3),
    }
    best = best_interleaved(list(cases.values()), args.repeat)
    for name, t in zip(cases, best):
        print(f"{name:24s} {t / n * 1e6:7.2f} s per million points")


if __name__ == "__main__":
    main()
