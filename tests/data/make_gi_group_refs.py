"""Render the Cycles 5.0.1 references of light groups with indirect light
(run once).

    .venv/bin/python tests/data/make_gi_group_refs.py [--samples N]

The light-rule "groups" scene (tests/data/light_rule_scenes.py: "warm"
PointWarm, "cool" PointExposure and PointTemperature) with one diffuse
bounce (tools/bench/cycles_reference.cycles_settings(diffuse_bounces=1),
pixel-centre Gaussian 0.01 px filter), two seeds of N/2 samples averaged:
tests/data/cycles_gi_groups_{combined,warm,cool}.exr (Combined and the
Combined_<group> passes, RGB), the per-pixel noise in each header.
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
from make_cycles_refs import LUMINANCE, write_rgb  # noqa: E402
from make_light_rule_refs import _read_layers  # noqa: E402
from tools.bench.cycles_reference import cycles_settings  # noqa: E402

PASSES = {"combined": "Combined", "warm": "Combined_warm", "cool": "Combined_cool"}


def render(samples, seed, tmp):
    scene = light_rule_scenes.build("groups")
    cycles_settings(scene, samples, seed, diffuse_bounces=1)
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    path = os.path.join(tmp, f"gi_groups_{seed}.exr")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return _read_layers(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=4096)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        a = render(args.samples // 2, 1, tmp)
        b = render(args.samples // 2, 2, tmp)
    for name, layer in PASSES.items():
        ref = 0.5 * (a[layer] + b[layer])
        y = ref @ LUMINANCE
        mask = y > 0.01 * y.mean()
        noise = float(np.sqrt(np.mean((np.abs((a[layer] - b[layer]) @ LUMINANCE)[mask] / 2 / y[mask]) ** 2)))
        path = os.path.join(HERE, f"cycles_gi_groups_{name}.exr")
        write_rgb(path, ref, {"lightcuts:samples": args.samples, "lightcuts:noise_rel": noise,
                              "lightcuts:kind": f"gi_groups_{name}"})
        print(f"{name}: {args.samples} spp, per-pixel relative noise (rms) {100 * noise:.3f}% -> {path}", flush=True)


if __name__ == "__main__":
    main()
