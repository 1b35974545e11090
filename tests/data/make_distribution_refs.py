"""Render the converged Cycles references of the glossy-distribution matched
scenes (tests/addon/distribution_scenes.py; run once).

    .venv/bin/python tests/data/make_distribution_refs.py [--samples N] [--only DISTRIBUTION ...]

As make_specular_refs.py: two Cycles renders with seeds 1 and 2, N/2 samples
each (specular_scenes.cycles_settings_specular), averaged and written as
tests/data/cycles_dist_<distribution>_<roughness x 10>.exr with the noise
estimate in its header.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import distribution_scenes  # noqa: E402
import make_cycles_refs  # noqa: E402
import specular_scenes  # noqa: E402

DEFAULT_SAMPLES = 4096


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, help="total samples (split over two seeds)")
    ap.add_argument("--out", default=HERE)
    ap.add_argument("--only", nargs="*", default=None, help="distributions to render (default: every case)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for dist, rough in distribution_scenes.CASES:
            if args.only and dist not in args.only:
                continue
            make_cycles_refs.converge_scene(lambda dist=dist, rough=rough: distribution_scenes.build_scene(dist, rough),
                                            specular_scenes.cycles_settings_specular, f"{dist} {rough:g}",
                                            args.samples,
                                            os.path.join(args.out, distribution_scenes.reference_name(dist, rough)),
                                            tmp)


if __name__ == "__main__":
    main()
