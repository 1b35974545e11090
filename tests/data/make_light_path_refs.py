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

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import make_cycles_refs  # noqa: E402
import light_path_scenes  # noqa: E402

DEFAULT_SAMPLES = 4096


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    kinds = list(light_path_scenes.KINDS)
    ap.add_argument("kinds", nargs="*", default=kinds, help=f"any of {', '.join(kinds)} (default: all)")
    ap.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, help="total samples (split over two seeds)")
    ap.add_argument("--out", default=HERE)
    args = ap.parse_args(argv)
    unknown = sorted(set(args.kinds) - set(kinds))
    if unknown:
        ap.error(f"unknown kinds {unknown}: expected any of {kinds}")
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.kinds:
            make_cycles_refs.converge_scene(lambda kind=kind: light_path_scenes.build_scene(kind),
                                            light_path_scenes.cycles_settings, kind, args.samples,
                                            os.path.join(args.out, f"cycles_lpath_{kind}.exr"), tmp)


if __name__ == "__main__":
    main()
