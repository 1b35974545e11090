"""The Wave, Magic and Brick Textures' cost per hit (lightcuts_core.wave, .magic, .brick).

    .venv/bin/python -m tools.bench.bench_wave_magic [--points N] [--repeat R]

Prints, per setting, the best-of-R CPU time (time.thread_time: numpy on
one thread) of evaluating the node at N random points, as ms per million
points, the settings interleaved per round (tools/bench/timers.py).
"""

from __future__ import annotations

import argparse

import numpy as np

from lightcuts_core import brick, magic, wave
from tools.bench.timers import best_interleaved


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    p = np.random.default_rng(1).uniform(-3, 3, (args.points, 3)).astype(np.float32)
    cases = {
        "Wave Bands X, sine": lambda: wave.tex_wave(p, 5.0, 0.0, 2.0, 1.0, 0.5, 0.0),
        "Wave Rings, Distortion 2, Detail 2": lambda: wave.tex_wave(p, 5.0, 2.0, 2.0, 1.0, 0.5, 0.0, "RINGS",
                                                                    "X", "SPHERICAL", "SIN"),
        "Magic Depth 2": lambda: magic.tex_magic(p, 5.0, 1.0, 2),
        "Magic Depth 10": lambda: magic.tex_magic(p, 5.0, 1.0, 10),
        "Brick, Offset and Squash": lambda: brick.tex_brick(p, (0.8, 0.3, 0.1), (0.2, 0.6, 0.9), (0.9,) * 3, 5.0, 0.02,
                                                            0.1, 0.0, 0.5, 0.25, 0.5, 2, 1.5, 2),
    }
    best = best_interleaved(list(cases.values()), args.repeat)
    for name, t in zip(cases, best):
        print(f"{name:36s} {1e3 * t / args.points * 1e6:8.0f} ms per million points")


if __name__ == "__main__":
    main()
