"""Render the converged Cycles references of the Filter Glossy matched scene
(tests/addon/filter_glossy_scenes.py; run once).

    .venv/bin/python tests/data/make_filter_glossy_refs.py [--samples N] [--plate metal glass]

As make_specular_refs.py: per Filter Glossy value (filter_glossy_scenes.
BLUR_VALUES: 1, Cycles' default, and 0, off) two Cycles renders with seeds
1 and 2, N/2 samples each (filter_glossy_scenes.cycles_settings: direct
light plus specular bounces, no diffuse bounces, pixel-centre Gaussian
0.01 px filter), averaged and written as
tests/data/cycles_filter_glossy_<value>.exr (the glass plate's:
cycles_filter_glossy_glass_<value>.exr) with the noise estimate in its
header.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import filter_glossy_scenes  # noqa: E402
import make_cycles_refs  # noqa: E402

DEFAULT_SAMPLES = 4096


def reference_name(blur: float, plate: str = "metal") -> str:
    return f"cycles_filter_glossy_{blur:g}.exr" if plate == "metal" else f"cycles_filter_glossy_{plate}_{blur:g}.exr"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, help="total samples (split over two seeds)")
    ap.add_argument("--out", default=HERE)
    ap.add_argument("--plate", nargs="*", default=["metal"], choices=filter_glossy_scenes.PLATES,
                    help="the plate's kinds (default: metal)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for plate in args.plate:
            for blur in filter_glossy_scenes.BLUR_VALUES:
                make_cycles_refs.converge_scene(
                    lambda blur=blur, plate=plate: filter_glossy_scenes.build_scene(blur, plate=plate),
                    filter_glossy_scenes.cycles_settings, f"filter_glossy_{plate}_{blur:g}", args.samples,
                    os.path.join(args.out, reference_name(blur, plate)), tmp)


if __name__ == "__main__":
    main()
