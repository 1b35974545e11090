"""The GI systematic error split between direct and indirect light: the
conference with Lightcuts direct only against Cycles direct only (the
gi.py reference's settings with 0 bounces), and against the GI run's
saved images.

    .venv/bin/python -m tools.bench.gi_direct_split --gi-dir DIR --gi-ref EXR --gi-ref-noise E
        [--scale 25] [--ref-samples 512] [--seeds 0,1] [--cache DIR]

--gi-dir: a ``gi.py --save`` directory (lightcuts_gi_seed*.exr), --gi-ref
its Cycles reference (the same scale, caustics as there). With e_d the
per-pixel luminance error of Lightcuts' direct image (the mean over
--seeds) against Cycles' direct-only render and e the GI error (the mean
over the GI seeds against --gi-ref), the indirect part's error is
e_i = e - e_d. Each part's systematic RMS relative to the GI reference's
mean: RMS(e_x)^2 minus the noise left in it (the seeds' variance / n and
the reference's noise^2), and the share of sum e^2 held by the worst 1%
of the GI pixels that each part carries. The indirect part's noise is
taken as the sum of both renders' (Lightcuts' direct noise in the GI
renders is not the direct-only renders': other trees), so the cross term
2 cov(e_d, e_i) holds the rest. Then the GI systematic part within the
direct error's worst 1% of the pixels and in the others.
"""

from __future__ import annotations

import argparse
import glob
import math
import os
import tempfile
import types

import numpy as np


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gi-dir", required=True)
    parser.add_argument("--gi-ref", required=True)
    parser.add_argument("--gi-ref-noise", type=float, required=True)
    parser.add_argument("--scale", type=int, default=25)
    parser.add_argument("--ref-samples", type=int, default=512)
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "lightcuts_bench_gi"))
    args = parser.parse_args(argv)
    from lightcuts_addon import register
    from tools.bench import gi
    register()
    from lightcuts_core.shading import LUMINANCE64
    g = types.SimpleNamespace(blend=gi.DEFAULT_BLEND, scale=args.scale, diffuse=False, ref_samples=args.ref_samples,
                              bounces=0, caustics="off", transparent="file", threads=2, vpl_budget=0,
                              vpl_clamp=None, compensation=None, visibility_grid=False, cache=args.cache)
    tmp = tempfile.mkdtemp(prefix="gi_direct_split_")
    ref_d, noise_d, secs, cached = gi.converged_reference(g, tmp)
    print(f"Cycles direct only ({args.ref_samples} spp, 0 bounces): noise {100 * noise_d:.2f}%, "
          f"{'cached' if cached else f'{secs:.0f} s'}", flush=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    imgs = []
    for s in seeds:
        img, stats = gi.render_lightcuts(types.SimpleNamespace(**dict(vars(g), bounces=4)), False, tmp, seed=s)
        imgs.append(img.astype(np.float64) @ LUMINANCE64)
        print(f"  Lightcuts direct seed {s}: cut {stats.get('cut_mean', 0):.1f}, lum. "
              f"{imgs[-1].mean() / (ref_d @ LUMINANCE64).mean():.4f} of Cycles'", flush=True)
    yd = np.stack(imgs)
    yrd = ref_d.astype(np.float64) @ LUMINANCE64
    gis = sorted(glob.glob(os.path.join(args.gi_dir, "lightcuts_gi_seed*.exr")))
    yg = np.stack([gi.read_rgb(p).astype(np.float64) @ LUMINANCE64 for p in gis])
    yrg = gi.read_rgb(args.gi_ref).astype(np.float64) @ LUMINANCE64
    m = yrg.mean()
    nd, ng = len(seeds), len(gis)
    var_d = yd.var(0, ddof=1).mean() if nd > 1 else 0.0
    var_g = yg.var(0, ddof=1).mean() if ng > 1 else 0.0
    e_d = yd.mean(0) - yrd
    e = yg.mean(0) - yrg
    e_i = e - e_d
    ref_noise_d2 = (noise_d * yrd.mean()) ** 2      # absolute: noise is relative to its own mean
    ref_noise_g2 = (args.gi_ref_noise * m) ** 2

    def sys_rms(x, noise2):
        return math.sqrt(max(float(np.mean(x ** 2)) - noise2, 0.0)) / m

    s_d = sys_rms(e_d, var_d / max(nd, 1) + ref_noise_d2)
    s_g = sys_rms(e, var_g / max(ng, 1) + ref_noise_g2)
    s_i = sys_rms(e_i, var_d / max(nd, 1) + ref_noise_d2 + var_g / max(ng, 1) + ref_noise_g2)
    print(f"{yd.shape[2]} x {yd.shape[1]}, direct share of the GI reference's light {yrd.mean() / m:.3f}")
    print(f"bias (of the GI reference's mean): direct {100 * e_d.mean() / m:+.2f}%, "
          f"indirect {100 * e_i.mean() / m:+.2f}%, GI {100 * e.mean() / m:+.2f}%")
    print(f"systematic RMS (of the GI reference's mean, noise removed): direct {100 * s_d:.2f}%, "
          f"indirect {100 * s_i:.2f}%, GI {100 * s_g:.2f}%  (direct alone of its own mean: "
          f"{100 * s_d * m / yrd.mean():.2f}%; Lightcuts direct seeds' noise {100 * math.sqrt(var_d) / m:.2f}%)")
    k = max(1, int(round(0.01 * e.size)))
    worst = np.argsort((e ** 2).ravel())[::-1][:k]
    tot = float((e ** 2).sum())
    print(f"the GI error's worst 1% ({k} pixels) hold {100 * (e.ravel()[worst] ** 2).sum() / tot:.0f}% of sum e^2; "
          f"there sum e_d^2 / sum e^2 = {(e_d.ravel()[worst] ** 2).sum() / (e.ravel()[worst] ** 2).sum():.2f}, "
          f"sum e_i^2 / sum e^2 = {(e_i.ravel()[worst] ** 2).sum() / (e.ravel()[worst] ** 2).sum():.2f}")
    kd = np.argsort((e_d ** 2).ravel())[::-1][:k]
    print(f"the direct error's worst 1% hold {100 * (e_d.ravel()[kd] ** 2).sum() / (e_d ** 2).sum():.0f}% of sum e_d^2; "
          f"overlap with the GI's worst 1%: {len(np.intersect1d(kd, worst))} of {k} pixels")
    # the direct error's worst 1% (sub-pixel silhouettes, docs/ACCURACY.md) against the rest,
    # sum e^2 / N less their share of the noise (spread evenly: an approximation)
    noise_g2 = var_g / max(ng, 1) + ref_noise_g2
    sel = np.zeros(e.size, bool)
    sel[kd] = True
    for name, part in (("the direct error's worst 1%", sel), ("the rest", ~sel)):
        s2 = float((e.ravel()[part] ** 2).sum()) / e.size - part.mean() * noise_g2
        print(f"  {name}: GI systematic^2 {1e4 * s2 / m ** 2:.2f} %^2 of {1e4 * s_g ** 2:.2f} "
              f"({max(s2, 0) / max(s_g ** 2 * m ** 2, 1e-300):.0%}); sum e_d^2 / N there "
              f"{1e4 * float((e_d.ravel()[part] ** 2).sum()) / e.size / m ** 2:.2f} %^2 (noise in it "
              f"{1e4 * part.mean() * (var_d / max(nd, 1) + ref_noise_d2) / m ** 2:.2f})")
    np.save(os.path.join(tmp, "e_d.npy"), e_d)
    np.save(os.path.join(tmp, "e.npy"), e)
    print(f"maps: {tmp}/e_d.npy, e.npy")


if __name__ == "__main__":
    main()
