"""Render the converged Cycles references of the IES scene (run once).

    .venv/bin/python tests/data/make_ies_refs.py [NAME ...] [--samples N]

tests/data/ies_scenes.py rendered by Cycles 5.0.1 with the
matched-scene settings (direct light, pixel-centre Gaussian 0.01 px
filter), two seeds of N/2 samples averaged (make_cycles_refs.converge):
tests/data/cycles_ies_<name>.exr.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import ies_scenes  # noqa: E402
import matched_scenes  # noqa: E402
from make_cycles_refs import converge_scene  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(ies_scenes.NAMES))
    ap.add_argument("--samples", type=int, default=256)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            converge_scene(lambda name=name: ies_scenes.build(name), matched_scenes.cycles_settings,
                           f"ies_{name}", args.samples, os.path.join(HERE, f"cycles_ies_{name}.exr"), tmp)


if __name__ == "__main__":
    main()
