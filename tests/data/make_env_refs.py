"""Render the converged Cycles references of the environment-map scenes
(tests/data/env_scenes.py; run once):

    .venv/bin/python tests/data/make_env_refs.py [KIND ...] [--samples N]

Only the "bright" kind and the node-graph worlds (env_scenes.GRAPH_KINDS) need
a reference of their own (tests/data/env_<kind>.exr);
"constant" is compared with the uniform world's tests/data/cycles_world.exr.
As tests/data/make_cycles_refs.py: two Cycles renders with different seeds,
N/2 samples each (matched_scenes.cycles_settings: direct light only,
pixel-centre filter, no denoising / adaptive sampling, CPU), averaged,
written as RGB float32 EXR (zip) with the rms per-pixel relative noise
estimate in the header ("lightcuts:noise_rel").
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import env_scenes  # noqa: E402
import matched_scenes  # noqa: E402
from make_cycles_refs import converge_scene  # noqa: E402

DEFAULT_SAMPLES = {"bright": 8192, "constant": 8192, "sky_preetham": 2048, "sky_multiple": 2048, "light_path": 2048,
                   "gradient": 2048}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kinds", nargs="*", default=["bright"])
    ap.add_argument("--samples", type=int, default=None, help="total samples (split over two seeds)")
    ap.add_argument("--out", default=HERE)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.kinds:
            converge_scene(lambda kind=kind: env_scenes.build_env_scene(kind), matched_scenes.cycles_settings,
                           f"env_{kind}", args.samples or DEFAULT_SAMPLES[kind],
                           os.path.join(args.out, f"env_{kind}.exr"), tmp)


if __name__ == "__main__":
    main()
