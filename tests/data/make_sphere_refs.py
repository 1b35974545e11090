"""Render the converged Cycles reference of the sphere-light scene (run once).

    .venv/bin/python tests/data/make_sphere_refs.py [--samples N]

tests/data/sphere_scenes.py rendered by Cycles 5.0.1 (the matched-scene
settings), two seeds of N/2 samples averaged into
tests/data/cycles_sphere.exr (make_cycles_refs.converge).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import bpy  # noqa: E402

import matched_scenes  # noqa: E402
import sphere_scenes  # noqa: E402
from tools.bench.cycles_reference import read_rgb  # noqa: E402
from make_cycles_refs import converge  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=8192)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        def render(n, seed):
            scene = sphere_scenes.build_sphere_scene()
            matched_scenes.cycles_settings(scene, n, seed)
            path = os.path.join(tmp, f"sphere_{seed}.exr")
            scene.render.filepath = path
            bpy.ops.render.render(write_still=True)
            return read_rgb(path)
        converge(render, "sphere", args.samples, os.path.join(HERE, "cycles_sphere.exr"))


if __name__ == "__main__":
    main()
