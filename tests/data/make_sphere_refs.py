"""Render the converged Cycles reference of the sphere-light scene (run once).

    .venv/bin/python tests/data/make_sphere_refs.py [--samples N] [--only sphere|sphere_soft|sphere_spot|sphere_horizon|spot_horizon]

tests/data/sphere_scenes.py rendered by Cycles 5.0.1 (the matched-scene
settings), two seeds of N/2 samples averaged into
tests/data/cycles_<name>.exr (make_cycles_refs.converge): sphere (Soft
Falloff off), sphere_soft (on), sphere_spot (spots of radius > 0),
sphere_horizon (Soft Falloff through the floor: the horizon case),
spot_horizon (a spot of radius 0.3 m with Soft Falloff, 0.25 m up, aimed
along the floor).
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


BUILDERS = {"sphere": sphere_scenes.build_sphere_scene,
            "sphere_soft": lambda: sphere_scenes.build_sphere_scene(soft=True),
            "sphere_spot": sphere_scenes.build_spot_sphere_scene,
            "sphere_horizon": sphere_scenes.build_sphere_horizon_scene,
            "spot_horizon": sphere_scenes.build_spot_horizon_scene}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=8192)
    ap.add_argument("--only", choices=sorted(BUILDERS))
    args = ap.parse_args(argv)
    for name, build in BUILDERS.items():
        if args.only and name != args.only:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            def render(n, seed):
                scene = build()
                matched_scenes.cycles_settings(scene, n, seed)
                path = os.path.join(tmp, f"{name}_{seed}.exr")
                scene.render.filepath = path
                bpy.ops.render.render(write_still=True)
                return read_rgb(path)
            converge(render, name, args.samples, os.path.join(HERE, f"cycles_{name}.exr"))


if __name__ == "__main__":
    main()
