"""Render the converged Cycles reference of the textured screen (run once).

    .venv/bin/python tests/data/make_textured_screen_ref.py [--samples N]

tests/addon/textured_screen_scene.py rendered by Cycles with direct light
plus specular bounces (specular_scenes.cycles_settings_specular), two seeds
averaged (make_cycles_refs.converge) into tests/data/cycles_textured_screen.exr.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)
sys.path.insert(0, HERE)

import specular_scenes  # noqa: E402
import textured_screen_scene  # noqa: E402
from make_cycles_refs import converge_scene  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=textured_screen_scene.SAMPLES)
    ap.add_argument("--out", default=os.path.join(HERE, "cycles_textured_screen.exr"))
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        converge_scene(textured_screen_scene.build_scene, specular_scenes.cycles_settings_specular,
                       "textured_screen", args.samples, args.out, tmp)


if __name__ == "__main__":
    main()
