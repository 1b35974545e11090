"""Render the Cycles 5.0.1 references of the shadow-catcher scene (run once).

    .venv/bin/python tests/data/make_catcher_refs.py [--samples N]

tests/data/catcher_scenes.py with the matched-scene settings (direct
light, pixel-centre Gaussian 0.01 px filter), two seeds of N/2 samples
averaged: tests/data/cycles_catcher.exr, Combined's RGBA in R, G, B, A
(the approximate shadow catcher: the Shadow Catcher pass off), and
tests/data/cycles_catcher_pass.exr with the pass on: Combined's RGBA and
the Shadow Catcher pass's RGB in channels 4-6, and
tests/data/cycles_catcher_opaque.exr (the film opaque under a world:
Combined's RGBA).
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

import catcher_scenes  # noqa: E402
import matched_scenes  # noqa: E402
from tools.bench.cycles_reference import read_layers, write_rgb  # noqa: E402


def _read(path):
    """{'Combined': (H,W,4), 'Shadow Catcher': (H,W,3)} of a Blender multilayer EXR."""
    chans = read_layers(path)
    out = {"Combined": np.stack([chans["Combined"][c] for c in "RGBA"], -1)}
    if "Shadow Catcher" in chans:
        out["Shadow Catcher"] = np.stack([chans["Shadow Catcher"][c] for c in "RGB"], -1)
    return out


def render(samples, seed, pass_on, tmp, opaque=False):
    scene = catcher_scenes.build(pass_on, opaque)
    matched_scenes.cycles_settings(scene, samples, seed)
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    path = os.path.join(tmp, f"catcher_{int(pass_on)}_{int(opaque)}_{seed}.exr")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return _read(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2048)
    ap.add_argument("names", nargs="*", default=["cycles_catcher.exr", "cycles_catcher_pass.exr",
                                                 "cycles_catcher_opaque.exr"])
    args = ap.parse_args(argv)
    kinds = {"cycles_catcher.exr": (False, False), "cycles_catcher_pass.exr": (True, False),
             "cycles_catcher_opaque.exr": (False, True)}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            pass_on, opaque = kinds[name]
            a = render(args.samples // 2, 1, pass_on, tmp, opaque)
            b = render(args.samples // 2, 2, pass_on, tmp, opaque)
            planes = [0.5 * (a["Combined"] + b["Combined"])]
            if pass_on:
                planes.append(0.5 * (a["Shadow Catcher"] + b["Shadow Catcher"]))
            ref = np.concatenate(planes, -1)
            diff = np.abs(a["Combined"][..., 3] - b["Combined"][..., 3]) / 2
            noise = float(np.sqrt(np.mean(diff ** 2)))
            write_rgb(os.path.join(HERE, name), ref, {"lightcuts:samples": args.samples,
                                                    "lightcuts:alpha_noise_abs": noise})
            print(f"{name}: {args.samples} spp, alpha noise (rms, absolute) {noise:.5f}", flush=True)


if __name__ == "__main__":
    main()
