"""Render the converged Cycles references of the sun-disc scenes
(tests/data/sky_sun_scenes.py; run once):

    .venv/bin/python tests/data/make_sky_sun_refs.py [KIND ...] [--samples N]

As make_cycles_refs.py: two Cycles renders with seeds 1 and 2, N/2 samples
each (sky_sun_scenes.cycles_settings), averaged and written as
tests/data/sky_sun_<kind>.exr with the noise estimate in its header.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import kind_refs  # noqa: E402
import sky_sun_scenes  # noqa: E402

# the camera-seen sky and the mirror are deterministic per pixel-centre ray
# (a background lookup): few samples converge them
SAMPLES = {"floor_half": 1024, "seen": 16, "mirror": 16, "glossy": 1024}

REFS = kind_refs.KindRefs(sky_sun_scenes.KINDS, sky_sun_scenes.build_scene, sky_sun_scenes.cycles_settings,
                          "sky_sun_{kind}.exr", samples=SAMPLES, label="sky_sun_{kind}")


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
