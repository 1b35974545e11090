"""Render the converged Cycles references of the depth-of-field scenes (run once).

    .venv/bin/python tests/data/make_dof_refs.py [KIND ...] [--samples N]

For each kind of tests/data/dof_scenes.py: two Cycles 5.0.1 renders of N/2
samples (seeds 1 and 2; the matched-scene settings: direct light only,
Gaussian 0.01 px pixel filter, so that the samples differ only by their lens
position), averaged into tests/data/cycles_dof_<kind>.exr with the noise
estimate in the header (make_cycles_refs.converge).
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import dof_scenes  # noqa: E402
import kind_refs  # noqa: E402
import matched_scenes  # noqa: E402

REFS = kind_refs.KindRefs(tuple(dof_scenes.KINDS), dof_scenes.build_dof_scene, matched_scenes.cycles_settings,
                          "cycles_dof_{kind}.exr", samples=4096, label="dof_{kind}", out_option=False)


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
