"""Render the converged Cycles references of the light node-tree scenes (run once).

    .venv/bin/python tests/data/make_light_node_refs.py [NAME ...] [--samples N]

tests/data/light_node_scenes.py rendered by Cycles 5.0.1 with the
matched-scene settings (direct light, pixel-centre Gaussian 0.01 px
filter), two seeds of N/2 samples averaged (make_cycles_refs.converge):
tests/data/cycles_lightnodes_<name>.exr.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import kind_refs  # noqa: E402
import light_node_scenes  # noqa: E402
import matched_scenes  # noqa: E402

REFS = kind_refs.KindRefs(tuple(light_node_scenes.NAMES), light_node_scenes.build, matched_scenes.cycles_settings,
                          "cycles_lightnodes_{kind}.exr", samples=4096, label="lightnodes_{kind}",
                          out_option=False, positional="names")


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
