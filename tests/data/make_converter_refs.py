"""Render the converged Cycles references of the converter scenes (run once).

    .venv/bin/python tests/data/make_converter_refs.py [KIND ...] [--samples N]

For each kind of tests/addon/converter_scenes.py: two Cycles renders with
different seeds (direct light only, pixel-centre Gaussian 0.01 px filter,
make_cycles_refs.converge), averaged and written as
tests/data/cycles_conv_<kind>.exr with the noise estimate in its header.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import converter_scenes  # noqa: E402
import kind_refs  # noqa: E402

REFS = kind_refs.KindRefs(tuple(converter_scenes.KINDS), converter_scenes.build_scene,
                          converter_scenes.cycles_settings, "cycles_conv_{kind}.exr",
                          samples=converter_scenes.SAMPLES)


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
