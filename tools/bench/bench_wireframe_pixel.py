"""The Wireframe's Pixel Size cost per camera sample (lightcuts_core/
ray_differentials.py): the camera rays' differentials (camera_differentials:
two more generate_rays) and the pixel width at the hits (pixel_width),
against generate_rays itself and the world-units wireframe op on the same
points (random triangles), best of R interleaved, CPU of one thread.

    .venv/bin/python -m tools.bench.bench_wireframe_pixel [--samples N] [--repeat R]
"""

from __future__ import annotations

import argparse

import numpy as np

from lightcuts_core import ray_differentials as rd
from lightcuts_core import node_programs as sn
from lightcuts_core import testscenes
from lightcuts_core.camera import generate_rays
from tools.bench.timers import best_interleaved


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    n = args.samples
    scene = testscenes.tiny_scene(1000, max(n // 1000, 1))
    rng = np.random.default_rng(0)
    px, py = rng.uniform(0, scene.width, n), rng.uniform(0, scene.height, n)
    tris = rng.uniform(-1, 1, (n, 3, 3)).astype(np.float32)
    pos = tris.mean(axis=1)
    ng = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]).astype(np.float32)
    wi = rng.normal(size=(n, 3)).astype(np.float32)
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    dp = rng.uniform(1e-3, 1e-2, n).astype(np.float32)
    ctx = sn.Context(n, pos, ng, ng, wi, None, lambda name: None, triangles_fn=lambda: tris, dP=dp)
    wire = sn.OPS["wireframe"].fn
    times = best_interleaved([lambda: generate_rays(scene, px, py),
                              lambda: rd.camera_differentials(scene, px, py),
                              lambda: rd.pixel_width(dp, ng, wi),
                              lambda: wire(ctx, [[0.05]], {}),
                              lambda: wire(ctx, [[2.0]], {"pixel_size": True})], args.repeat)
    per = 1e6 / n
    for label, t in zip(("generate_rays", "camera_differentials", "pixel_width", "wireframe (world units)",
                         "wireframe (Pixel Size)"), times):
        print(f"{label:26s} {t * per:7.3f} s per million")


if __name__ == "__main__":
    main()
