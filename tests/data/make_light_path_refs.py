"""Render the converged Cycles references of the Light Path matched scenes
(tests/addon/light_path_scenes.py; run once).

    .venv/bin/python tests/data/make_light_path_refs.py [KIND ...] [--samples N]

As make_specular_refs.py: two Cycles renders with seeds 1 and 2, N/2
samples each (direct light plus specular bounces, no diffuse bounces,
pixel-centre Gaussian 0.01 px filter, denoising and adaptive sampling off,
CPU), averaged and written as tests/data/cycles_lpath_<kind>.exr with the
noise estimate in its header.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import kind_refs  # noqa: E402
import light_path_scenes  # noqa: E402

REFS = kind_refs.KindRefs(tuple(light_path_scenes.KINDS), light_path_scenes.build_scene,
                          light_path_scenes.cycles_settings, "cycles_lpath_{kind}.exr", samples=4096)


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
