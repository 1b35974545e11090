"""The session-17 surface nodes' cost per hit: Environment Texture
(lightcuts_core.environment_texture), Light Falloff (.light_falloff), the
Sky Texture's Preetham model (.sky) and the IES Texture (.ies on a
surface, the node_programs op), against an Image Texture lookup of the same
image (textures.lookup) for scale.

    .venv/bin/python -m tools.bench.bench_surface_nodes [--points N] [--repeat R]

Prints, per node, the best-of-R CPU time (time.thread_time: numpy on one
thread) at N random points as ms per million points, the nodes interleaved
per round (tools/bench/timers.py).
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from lightcuts_core import environment_texture, light_falloff, node_programs, sky, textures
from lightcuts_core.ies import load_ies
from tools.bench.timers import best_interleaved

IES_FILE = os.path.join(os.path.dirname(__file__), "..", "..", "tests", "data", "ies", "asymmetric_spot.ies")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(1)
    d = rng.normal(size=(args.points, 3)).astype(np.float32)
    uv = rng.uniform(0, 1, (args.points, 2)).astype(np.float32)
    length = rng.uniform(1, 10, args.points).astype(np.float32)
    px = rng.uniform(0, 1, (512, 1024, 4)).astype(np.float32)
    tex = textures.ImageTexture("env", px)
    preetham = sky.preetham_sky((0.3, 0.5, 0.8124038), 2.2)
    profile = load_ies(IES_FILE)
    params = {"h_angles": profile.h_angles.tolist(), "v_angles": profile.v_angles.tolist(),
              "intensity": profile.intensity.tolist()}
    up = np.tile(np.array([[0, 0, 1.0]], np.float32), (args.points, 1))
    ctx = node_programs.Context(args.points, up, up, up, up, None, lambda name: None)
    cases = {
        "Image Texture lookup (same image)": lambda: textures.lookup(tex, uv),
        "Environment, equirectangular": lambda: environment_texture.tex_environment(tex, d),
        "Environment, mirror ball": lambda: environment_texture.tex_environment(tex, d, "MIRROR_BALL"),
        "Light Falloff (Smooth 2)": lambda: light_falloff.light_falloff(np.float32(1.0), np.float32(2.0), length),
        "Sky Texture, Preetham": lambda: sky.sky_radiance_preetham(preetham, d),
        "IES Texture (op, profile from params)": lambda: node_programs.OPS["tex_ies"].fn(ctx, [d, [1.0]], params),
    }
    best = best_interleaved(list(cases.values()), args.repeat)
    for name, t in zip(cases, best):
        print(f"{name:40s} {1e3 * t / args.points * 1e6:8.0f} ms per million points")


if __name__ == "__main__":
    main()
