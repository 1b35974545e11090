"""The Ambient Occlusion node's cost per point (lightcuts_core.ambient_occlusion):
P floor points beside a wall (tests/core/test_ambient_occlusion's scene), the
node's estimate at S samples against the bare Embree occlusion rays it
traces (the same P x S rays), best of R interleaved, one thread.

    .venv/bin/python -m tools.bench.bench_ambient_occlusion [--points P] [--samples S ...] [--repeat R]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lightcuts_core import ambient_occlusion as ao
from lightcuts_core.raytrace import Tracer
from tools.bench.timers import best_interleaved


def _scene():
    def quad(a, b, c, d):
        a, b, c, d = (np.asarray(p, np.float32) for p in (a, b, c, d))
        return [np.stack([a, b, c]), np.stack([a, c, d])]
    tris = quad((-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0))
    tris += quad((-50, 1, 0), (50, 1, 0), (50, 1, 50), (-50, 1, 50))
    return Tracer(np.stack(tris), threads=1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--samples", type=int, nargs="+", default=[4, 16, 64])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    tracer = _scene()
    occ = ao.Occluder(tracer, 1e-4)
    rng = np.random.default_rng(0)
    p = args.points
    pos = np.stack([rng.uniform(-10, 10, p), rng.uniform(-2, 1, p), np.zeros(p)], 1)
    up = np.tile([[0.0, 0.0, 1.0]], (p, 1))
    dist = np.full(p, 1.0)
    for s in args.samples:
        d = ao.stratified_directions(pos, up, s).reshape(-1, 3)
        org = np.repeat(pos + up * 1e-4, d.shape[0] // p, axis=0)
        tfar = np.full(d.shape[0], 1.0)
        t_ao, t_rays = best_interleaved([lambda: ao.unoccluded_fraction(occ, pos, up, up, dist, s),
                                         lambda: tracer.occluded(org, d, tfar, threads=1)],
                                        args.repeat, time.perf_counter)
        print(f"samples {s:3d}: {p:,} points, AO {t_ao:.3f} s ({1e6 * t_ao / p:.2f} us/point), its rays alone "
              f"{t_rays:.3f} s: x{t_ao / t_rays:.2f}; mean AO "
              f"{ao.unoccluded_fraction(occ, pos[:2000], up[:2000], up[:2000], dist[:2000], s).mean():.3f}")


if __name__ == "__main__":
    main()
