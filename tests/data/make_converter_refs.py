"""Render the converged Cycles references of the converter scenes (run once).

    .venv/bin/python tests/data/make_converter_refs.py [KIND ...] [--samples N]

For each kind of tests/addon/converter_scenes.py: two Cycles renders with
different seeds (direct light only, pixel-centre Gaussian 0.01 px filter,
make_cycles_refs.converge), averaged and written as
tests/data/cycles_conv_<kind>.exr with the noise estimate in its header.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)
sys.path.insert(0, HERE)

import converter_scenes  # noqa: E402
from make_cycles_refs import converge_scene  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    kinds = list(converter_scenes.KINDS)
    ap.add_argument("kinds", nargs="*", default=kinds, help=f"any of {', '.join(kinds)} (default: all)")
    ap.add_argument("--samples", type=int, default=converter_scenes.SAMPLES, help="total samples (two seeds)")
    ap.add_argument("--out", default=HERE)
    args = ap.parse_args(argv)
    unknown = sorted(set(args.kinds) - set(kinds))
    if unknown:
        ap.error(f"unknown kinds {unknown}: expected any of {kinds}")
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.kinds:
            converge_scene(lambda kind=kind: converter_scenes.build_scene(kind), converter_scenes.cycles_settings,
                           kind, args.samples, os.path.join(args.out, f"cycles_conv_{kind}.exr"), tmp)


if __name__ == "__main__":
    main()
