"""Where Lightcuts' GI error sits: its per-render noise by spatial scale and
by region, and the 2-seed mean's bias by region, from the images that
tools/bench/gi.py --seeds 0,1 --save DIR kept.

    .venv/bin/python -m tools.bench.gi_noise DIR

DIR holds cycles_converged.exr, lightcuts_gi_seed0.exr, lightcuts_gi_seed1.exr
and lightcuts_direct.exr. Luminance (Rec. 709), every figure relative to
the reference's mean luminance. The per-render noise is (seed0 - seed1) /
sqrt 2 per pixel; its RMS over s x s-pixel block means shows its scale:
noise independent from pixel to pixel falls as 1 / s (printed beside it),
noise shared by neighbours (the VPLs' draw) stays. The share of the
squared noise held by the noisiest 1% / 10% of the pixels; the bias of the
two seeds' mean image in the top, middle and bottom thirds and in the left
quarter (the window blinds) and the rest.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from tools.bench.cycles_reference import read_rgb

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir")
    args = parser.parse_args(argv)

    def lum(name):
        return read_rgb(os.path.join(args.dir, name)).astype(np.float64) @ LUMINANCE

    ref, a, b = lum("cycles_converged.exr"), lum("lightcuts_gi_seed0.exr"), lum("lightcuts_gi_seed1.exr")
    direct = lum("lightcuts_direct.exr")
    m = ref.mean()
    h, w = ref.shape
    noise = (a - b) / np.sqrt(2)                       # one render's noise, per pixel
    e = (a + b) / 2 - ref                              # the 2-seed mean's error
    rms = 100 * np.sqrt((noise ** 2).mean()) / m
    print(f"luminance / Cycles: seed 0 {a.mean() / m:.4f}, seed 1 {b.mean() / m:.4f}; "
          f"indirect share of the image {(a - direct).mean() / a.mean():.3f}")
    print(f"per-render noise {rms:.2f}%; RMS of its s x s block means (independent pixels: {rms:.2f}% / s):")
    for s in (2, 4, 8, 20):
        hh, ww = h // s * s, w // s * s
        blocks = noise[:hh, :ww].reshape(hh // s, s, ww // s, s).mean(axis=(1, 3))
        print(f"  s = {s:2d}: {100 * np.sqrt((blocks ** 2).mean()) / m:.2f}% (independent: {rms / s:.2f}%)")
    n2 = np.sort((noise ** 2).ravel())[::-1]
    print(f"squared noise held by the noisiest 1% / 10% of the pixels: "
          f"{n2[:n2.size // 100].sum() / n2.sum():.0%} / {n2[:n2.size // 10].sum() / n2.sum():.0%}")
    print(f"bias of the 2-seed mean: {100 * e.mean() / m:+.2f}%")
    for name, sl in (("top third", np.s_[:h // 3]), ("middle third", np.s_[h // 3:2 * h // 3]),
                     ("bottom third", np.s_[2 * h // 3:]), ("left quarter", np.s_[:, :w // 4]),
                     ("the rest", np.s_[:, w // 4:])):
        print(f"  {name:>12}: noise {100 * np.sqrt((noise[sl] ** 2).mean()) / m:.2f}%, "
              f"bias {100 * e[sl].mean() / m:+.2f}%, {ref[sl].sum() / ref.sum():.0%} of the light")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
