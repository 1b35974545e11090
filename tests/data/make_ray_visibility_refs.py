"""Render the Cycles 5.0.1 references of the Ray Visibility > Glossy /
Transmission scenes (tests/data/ray_visibility_scenes.py; run once).

    .venv/bin/python tests/data/make_ray_visibility_refs.py [NAME ...] [--samples N]

As make_specular_refs.py (specular_scenes.cycles_settings_specular: direct
light plus specular bounces, pixel-centre Gaussian 0.01 px filter), two
seeds of N/2 samples averaged: tests/data/cycles_vis_<name>.exr.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import kind_refs  # noqa: E402
import ray_visibility_scenes  # noqa: E402
import specular_scenes  # noqa: E402

REFS = kind_refs.KindRefs(tuple(ray_visibility_scenes.NAMES), ray_visibility_scenes.build,
                          specular_scenes.cycles_settings_specular, "cycles_vis_{kind}.exr", samples=1024,
                          label="vis_{kind}", out_option=False, positional="names")


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
