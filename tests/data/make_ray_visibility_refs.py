"""Render the Cycles 5.0.1 references of the Ray Visibility > Glossy /
Transmission scenes (tests/data/ray_visibility_scenes.py; run once).

    .venv/bin/python tests/data/make_ray_visibility_refs.py [NAME ...] [--samples N]

As make_specular_refs.py (specular_scenes.cycles_settings_specular: direct
light plus specular bounces, pixel-centre Gaussian 0.01 px filter), two
seeds of N/2 samples averaged: tests/data/cycles_vis_<name>.exr.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import make_cycles_refs  # noqa: E402
import ray_visibility_scenes  # noqa: E402
import specular_scenes  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(ray_visibility_scenes.NAMES))
    ap.add_argument("--samples", type=int, default=1024)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            make_cycles_refs.converge_scene(lambda name=name: ray_visibility_scenes.build(name),
                                            specular_scenes.cycles_settings_specular, f"vis_{name}",
                                            args.samples, os.path.join(HERE, f"cycles_vis_{name}.exr"), tmp)


if __name__ == "__main__":
    main()
