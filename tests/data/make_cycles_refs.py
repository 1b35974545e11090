"""Render the converged Cycles references of the matched scenes (run once).

    .venv/bin/python tests/data/make_cycles_refs.py [KIND ...] [--samples N]

For each kind of tests/addon/matched_scenes.py: two Cycles renders with
different seeds, N/2 samples each (settings of matched_scenes.cycles_settings:
direct light only, pixel-centre Gaussian 0.01 px filter, denoising and
adaptive sampling off, CPU), averaged and written as
tests/data/cycles_<kind>.exr (RGB float32, zip). The half-difference of the
two renders estimates the noise of the average; it is printed and stored in
the EXR header ("lightcuts:noise_rel", mean per-pixel relative luminance
noise over the pixels brighter than 1% of the mean).

Kind "cornell" (issue 4, indirect light): the closed Cornell room of
matched_scenes.build_cornell with diffuse interreflection
(matched_scenes.cycles_settings_bounces: diffuse bounces = max bounces = 4,
as the Lightcuts engine's default indirect_bounces; glossy and transmission
0; Light Paths > Transparent the scene's own, Blender's default 8, as the
engine reads it, so bounce rays pass the area light; no clamping; the same
pixel-centre filter), written as tests/data/cycles_cornell.exr.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import bpy  # noqa: E402

import matched_scenes  # noqa: E402
from tools.bench.cycles_reference import read_rgb, write_rgb  # noqa: E402

# 4,096 (2 x 2,048): per-pixel noise 0.67% rms, 232 s on the shared 2 cores
CORNELL_SAMPLES = 4096
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
DEFAULT_SAMPLES = {"point": 16384, "spot": 16384, "area": 16384, "sun": 4096, "world": 16384,
                   "cornell": CORNELL_SAMPLES}


def render_cycles(kind, samples, seed, tmpdir):
    if kind == "cornell":
        scene = matched_scenes.build_cornell()
        matched_scenes.cycles_settings_bounces(scene, samples, seed)
    else:
        scene = matched_scenes.build_scene(kind)
        matched_scenes.cycles_settings(scene, samples, seed)
    return render_still(scene, os.path.join(tmpdir, f"{kind}_{seed}.exr"))


def render_still(scene, path):
    """Render `scene` as it is set up into the EXR `path` and read it back:
    (H, W, 3) float64."""
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return read_rgb(path)


def converge_scene(build, settings, label, samples, path, tmpdir):
    """converge() over Cycles renders of a fresh `build()` scene set up by
    `settings(scene, samples, seed)`, each rendered into `tmpdir`."""
    def render(n, seed):
        scene = build()
        settings(scene, n, seed)
        return render_still(scene, os.path.join(tmpdir, f"{label}_{seed}.exr"))
    converge(render, label, samples, path)


def converge(render, label, samples, path):
    """Average two renders `render(samples // 2, seed)` (seeds 1 and 2) into a
    reference written to `path`, with the rms per-pixel relative noise
    estimated from their difference in the header; prints a summary line."""
    t0 = time.time()
    a = render(samples // 2, 1)
    b = render(samples // 2, 2)
    ref = 0.5 * (a + b)
    y = ref @ LUMINANCE
    mask = y > 0.01 * y.mean()
    noise = np.abs((a - b) @ LUMINANCE)[mask] / 2 / y[mask]
    # |N(0, s)| has mean s sqrt(2/pi): report the rms estimate
    noise_rel = float(np.sqrt(np.mean(noise ** 2)))
    write_rgb(path, ref, {"lightcuts:samples": samples, "lightcuts:noise_rel": noise_rel,
                          "lightcuts:kind": label})
    print(f"{label}: {samples} spp, {time.time() - t0:.1f} s, per-pixel relative noise (rms) "
          f"{100 * noise_rel:.3f}%, mean luminance {y.mean():.5g}, {os.path.getsize(path)} bytes -> {path}",
          flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    kinds = list(matched_scenes.KINDS) + ["cornell"]
    ap.add_argument("kinds", nargs="*", default=kinds, help=f"any of {', '.join(kinds)} (default: all)")
    ap.add_argument("--samples", type=int, default=None, help="total samples (split over two seeds)")
    ap.add_argument("--out", default=HERE)
    args = ap.parse_args(argv)
    unknown = sorted(set(args.kinds) - set(kinds))
    if unknown:
        ap.error(f"unknown kinds {unknown}: expected any of {kinds}")
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.kinds:
            converge(lambda n, seed: render_cycles(kind, n, seed, tmp), kind,
                     args.samples or DEFAULT_SAMPLES[kind], os.path.join(args.out, f"cycles_{kind}.exr"))


if __name__ == "__main__":
    main()
