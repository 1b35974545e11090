"""Render the converged Cycles references of the light-rule scenes (run once).

    .venv/bin/python tests/data/make_light_rule_refs.py [NAME ...] [--samples N]

tests/data/light_rule_scenes.py rendered by Cycles 5.0.1 with the
matched-scene settings (direct light, pixel-centre Gaussian 0.01 px
filter), two seeds of N/2 samples averaged (make_cycles_refs.converge):
tests/data/cycles_rules_<name>.exr; for "groups" also each light group's
Combined_<group> pass, tests/data/cycles_rules_groups_<group>.exr; for
"holdout" also the alpha of one pixel-centre sample (exactly 0 or 1 at a
pixel centre), tests/data/cycles_rules_holdout_alpha.exr (in R, G, B).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import bpy  # noqa: E402

import light_rule_scenes  # noqa: E402
import matched_scenes  # noqa: E402
from make_cycles_refs import converge  # noqa: E402
from tools.bench.cycles_reference import read_layers  # noqa: E402


def _read_layers(path):
    """{pass name: (H,W,3) float64} of a Blender multilayer EXR (RGB passes),
    and "Combined.A"."""
    out = read_layers(path)
    layers = {k: np.stack([v[c] for c in "RGB"], -1) for k, v in out.items() if all(c in v for c in "RGB")}
    layers["Combined.A"] = out["Combined"]["A"]
    return layers


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(light_rule_scenes.NAMES))
    ap.add_argument("--samples", type=int, default=4096)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            layers = {}

            def render(n, seed, name=name, layers=layers):
                scene = light_rule_scenes.build(name)
                matched_scenes.cycles_settings(scene, n, seed)
                settings = scene.render.image_settings
                settings.media_type = "MULTI_LAYER_IMAGE"
                settings.file_format = "OPEN_EXR_MULTILAYER"
                settings.color_depth = "32"
                path = os.path.join(tmp, f"{name}_{seed}.exr")
                scene.render.filepath = path
                bpy.ops.render.render(write_still=True)
                passes = _read_layers(path)
                layers[seed] = passes
                layers[("alpha", seed)] = passes["Combined.A"]
                return passes["Combined"]

            converge(render, f"rules_{name}", args.samples, os.path.join(HERE, f"cycles_rules_{name}.exr"))
            if name == "holdout":
                from tools.bench.cycles_reference import write_rgb
                alpha = layers[("alpha", 1)]
                write_rgb(os.path.join(HERE, "cycles_rules_holdout_alpha.exr"),
                          np.repeat(alpha[..., None], 3, axis=2))
            if name == "groups":
                for group in light_rule_scenes.GROUPS:
                    key = f"Combined_{group}"
                    converge(lambda n, seed, key=key: layers[seed][key], f"rules_groups_{group}",
                             args.samples, os.path.join(HERE, f"cycles_rules_groups_{group}.exr"))


if __name__ == "__main__":
    main()
