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

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import env_scenes  # noqa: E402
import kind_refs  # noqa: E402
import matched_scenes  # noqa: E402

DEFAULT_SAMPLES = {"bright": 8192, "constant": 8192, "sky_preetham": 2048, "sky_multiple": 2048, "light_path": 2048,
                   "gradient": 2048, "sky_multiple_sun": 1024}

REFS = kind_refs.KindRefs(tuple(DEFAULT_SAMPLES), env_scenes.build_env_scene, matched_scenes.cycles_settings,
                          "env_{kind}.exr", samples=DEFAULT_SAMPLES, label="env_{kind}", default_kinds=("bright",))


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
