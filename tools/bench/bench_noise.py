"""The Noise Texture's cost per hit (lightcuts_core.noise), and what the
bake it replaces cost.

    .venv/bin/python -m tools.bench.bench_noise [--points N] [--repeat R] [--bake]

Prints, per setting, the best-of-R CPU time (time.thread_time: numpy on
one thread) of evaluating the node at N random points, as ms per million
points, the settings interleaved per round (tools/bench/timers.py). With
--bake: the CPU and wall seconds of the add-on's pre-render bake of
tests/addon/texture_scenes.py's "noise" floor (bpy; an empty bake cache),
for the add-on checked out (its own Noise Texture is no longer baked, so
run --bake from a checkout where it is: the numbers are the bake's).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lightcuts_core import noise
from tools.bench.timers import best_interleaved

# name -> (dimensions, type, detail, distortion, colour output)
CASES = {
    "3D fBM, Detail 2, Fac": (3, noise.FBM, 2.0, 0.0, False),
    "3D fBM, Detail 2, Color": (3, noise.FBM, 2.0, 0.0, True),
    "3D fBM, Detail 2, Distortion, Color": (3, noise.FBM, 2.0, 0.5, True),
    "2D fBM, Detail 2, Color": (2, noise.FBM, 2.0, 0.0, True),
    "4D fBM, Detail 2, Color": (4, noise.FBM, 2.0, 0.0, True),
    "3D Ridged, Detail 5.5, Fac": (3, noise.RIDGED_MULTIFRACTAL, 5.5, 0.0, False),
    "3D Hybrid, Detail 5.5, Fac": (3, noise.HYBRID_MULTIFRACTAL, 5.5, 0.0, False),
}


def bake_seconds():
    """(CPU s, wall s) of bake_procedurals on the "noise" texture scene."""
    import os
    import sys
    import tempfile
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    sys.path[:0] = [os.path.join(root, "tests", "addon"), os.path.join(root, "tests", "data")]
    os.environ.setdefault("LIGHTCUTS_CACHE_DIR", tempfile.mkdtemp())
    import lightcuts_addon
    import texture_scenes
    lightcuts_addon.register()
    from lightcuts_addon.bake import bake_procedurals
    scene = texture_scenes.build_scene("noise")
    c0, w0 = time.process_time(), time.perf_counter()
    baked, _ = bake_procedurals(scene)
    return baked, time.process_time() - c0, time.perf_counter() - w0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bake", action="store_true")
    args = ap.parse_args(argv)
    if args.bake:
        baked, cpu, wall = bake_seconds()
        print(f"bake of the 'noise' floor (64 x 48 view, {baked} socket baked): CPU {cpu:.2f} s, wall {wall:.2f} s")
        return
    rng = np.random.default_rng(1)
    p = rng.uniform(-3, 3, (args.points, 3)).astype(np.float32)
    w = rng.uniform(-3, 3, args.points).astype(np.float32)
    fns = [lambda c=c: noise.tex_noise(p, w, 4.0, c[2], 0.5, 2.0, 0.5, 1.5, c[3], c[0], c[1], True, c[4])
           for c in CASES.values()]
    best = best_interleaved(fns, args.repeat)
    for name, t in zip(CASES, best):
        print(f"{name:40s} {1e3 * t / args.points * 1e6:8.0f} ms per million points")


if __name__ == "__main__":
    main()
