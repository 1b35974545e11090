"""Render the converged Cycles references of the depth-of-field scenes (run once).

    .venv/bin/python tests/data/make_dof_refs.py [KIND ...] [--samples N]

For each kind of tests/data/dof_scenes.py: two Cycles 5.0.1 renders of N/2
samples (seeds 1 and 2; the matched-scene settings: direct light only,
Gaussian 0.01 px pixel filter, so that the samples differ only by their lens
position), averaged into tests/data/cycles_dof_<kind>.exr with the noise
estimate in the header (make_cycles_refs.converge).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import dof_scenes  # noqa: E402
import matched_scenes  # noqa: E402
from make_cycles_refs import converge_scene  # noqa: E402

SAMPLES = 4096


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kinds", nargs="*", default=list(dof_scenes.KINDS))
    ap.add_argument("--samples", type=int, default=SAMPLES)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.kinds:
            converge_scene(lambda kind=kind: dof_scenes.build_dof_scene(kind), matched_scenes.cycles_settings,
                           f"dof_{kind}", args.samples, os.path.join(HERE, f"cycles_dof_{kind}.exr"), tmp)


if __name__ == "__main__":
    main()
