"""Render the converged Cycles references of the Light Path world scenes
(tests/data/world_bounce_scenes.py; run once):

    .venv/bin/python tests/data/make_sky_sun_refs.py [KIND ...] [--samples N]

As make_cycles_refs.py: two Cycles renders with seeds 1 and 2, N/2 samples
each (world_bounce_scenes.cycles_settings), averaged and written as
tests/data/world_bounce_<kind>.exr with the noise estimate in its header.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon"), HERE]  # (run as a script)

import kind_refs  # noqa: E402
import world_bounce_scenes  # noqa: E402

# (the boxes lit by a constant-colour world, the mirror a background lookup)
SAMPLES = {"camera_ray": 512, "glossy_ray": 512}

REFS = kind_refs.KindRefs(world_bounce_scenes.KINDS, world_bounce_scenes.build_scene, world_bounce_scenes.cycles_settings,
                          "world_bounce_{kind}.exr", samples=SAMPLES, label="world_bounce_{kind}")


def main(argv=None):
    kind_refs.main(REFS, __doc__, argv)


if __name__ == "__main__":
    main()
