"""The Bevel node's cost per point (lightcuts_core.bevel): P floor points
beside a wall of the same object (tests/core/test_bevel's edge, within the
Radius of the wall), the node's normal at S samples against one Embree
closest-hit round of its P x S rays (each ray's first hit: the floor of
Embree's cost), best of R interleaved, wall time of one Embree thread.

    .venv/bin/python -m tools.bench.bench_bevel [--points P] [--samples S ...] [--repeat R]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lightcuts_core import ambient_occlusion as ao
from lightcuts_core import bevel
from lightcuts_core.raytrace import Tracer
from tools.bench.timers import best_interleaved


def _occluder():
    def quad(a, b, c, d):
        a, b, c, d = (np.asarray(p, np.float32) for p in (a, b, c, d))
        return [np.stack([a, b, c]), np.stack([a, c, d])]
    tris = np.stack(quad((-50, -50, 0), (0, -50, 0), (0, 50, 0), (-50, 50, 0))
                    + quad((0, -50, 0), (0, -50, 50), (0, 50, 50), (0, 50, 0)))
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return ao.Occluder(Tracer(tris, threads=1), 1e-4, tris, np.repeat(n[:, None], 3, axis=1).astype(np.float32),
                       np.zeros(len(tris), np.int32))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--samples", type=int, nargs="+", default=[4, 8, 16])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    occ = _occluder()
    rng = np.random.default_rng(0)
    p = args.points
    pos = np.stack([rng.uniform(-0.3, 0.0, p), rng.uniform(-40, 40, p), np.zeros(p)], 1)
    up = np.tile([[0.0, 0.0, 1.0]], (p, 1))
    tri = np.zeros(p, np.int64)
    back = np.zeros(p, bool)
    radius = np.full(p, 0.3)
    for s in args.samples:
        org = np.repeat(pos + up * 0.1, s, axis=0).astype(np.float32)
        d = np.tile(np.float32([0, 0, -1]), (p * s, 1))
        t_bevel, t_rays = best_interleaved([lambda: bevel.bevel_normal(occ, tri, pos, up, up, back, radius, s),
                                            lambda: occ.tracer.intersect(org, d, threads=1)],
                                           args.repeat, time.perf_counter)
        lean = bevel.bevel_normal(occ, tri[:2000], pos[:2000], up[:2000], up[:2000], back[:2000], radius[:2000], s)
        print(f"samples {s:3d}: {p:,} points, Bevel {t_bevel:.3f} s ({1e6 * t_bevel / p:.2f} us/point), one round "
              f"of its rays {t_rays:.3f} s: x{t_bevel / t_rays:.2f}; mean normal z {lean[:, 2].mean():.3f}")


if __name__ == "__main__":
    main()
