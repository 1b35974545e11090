"""Point and spot lights' shapes seen by rays (lightcuts_core.light_shapes):
what sphere_radiance costs with many shapes, through Embree's bounding
cubes against testing every (ray, shape) pair.

    .venv/bin/python tools/bench/bench_light_shapes.py [--shapes 2000] [--rays 100000]

Random shapes of radius 0.1 m in a 20 m box (disks, seen by glossy and
transmission rays, Blender's defaults) and random rays; prints the seconds
of each path for camera rays (which see none of them by default) and glossy
rays, and the rays that hit (the same for both paths).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lightcuts_core.light_shapes import sphere_radiance
from lightcuts_core.scene import AREA_CAMERA, AREA_GLOSSY, AREA_TRANSMISSION


class _Shapes:
    """The Scene.sphere_* arrays of n random shapes."""

    def __init__(self, n, rng):
        self.sphere_center = rng.uniform(-10, 10, (n, 3)).astype(np.float32)
        self.sphere_radius = np.full(n, 0.1, np.float32)
        self.sphere_radiance = np.ones((n, 3), np.float32)
        self.sphere_disk = np.ones(n, np.int32)
        self.sphere_visibility = np.full(n, AREA_GLOSSY | AREA_TRANSMISSION, np.int32)
        self.sphere_spot_axis = np.tile(np.float32([0, 0, -1]), (n, 1))
        self.sphere_spot_cos_half = np.full(n, -2.0, np.float32)
        self.sphere_spot_blend = np.zeros(n, np.float32)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", type=int, default=2000)
    ap.add_argument("--rays", type=int, default=100000)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    shapes = _Shapes(args.shapes, rng)
    o = rng.uniform(-10, 10, (args.rays, 3)).astype(np.float32)
    d = rng.normal(size=(args.rays, 3))
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    tmax = np.full(args.rays, np.inf, np.float32)
    for name, kind in (("camera", AREA_CAMERA), ("glossy", AREA_GLOSSY)):
        for path, direct in (("every pair", True), ("Embree cubes", False)):
            t0 = time.perf_counter()
            out = sphere_radiance(shapes, o, d, tmax, np.full(args.rays, kind, np.int32), direct=direct)
            dt = time.perf_counter() - t0
            print(f"{args.shapes} shapes x {args.rays} {name} rays, {path}: {dt:.2f} s, "
                  f"{int((out.max(1) > 0).sum())} rays hit", flush=True)


if __name__ == "__main__":
    main()
