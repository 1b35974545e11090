"""Render the converged Cycles references of the texture scenes (run once).

    .venv/bin/python tests/data/make_texture_refs.py [KIND ...] [--samples N]

For each kind of tests/addon/texture_scenes.py: two Cycles renders with
different seeds (direct light only, pixel-centre Gaussian 0.01 px filter,
make_cycles_refs.converge), averaged and written as
tests/data/cycles_tex_<kind>.exr with the noise estimate in its header.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import kind_refs  # noqa: E402
import texture_scenes  # noqa: E402

REFS = kind_refs.KindRefs(tuple(texture_scenes.KINDS), texture_scenes.build_scene, texture_scenes.cycles_settings,
                          "cycles_tex_{kind}.exr", samples=texture_scenes.SAMPLES,
                          default_samples=texture_scenes.DEFAULT_SAMPLES)


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
