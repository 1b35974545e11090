"""The clamp's removed energy on the conference and how much of it the
compensation puts back, against the exact sums over the same VPLs.

    .venv/bin/python -m tools.bench.clamp_removed [--scale 25] [--pixels 400] [--seeds 0]
        [--threads 2] [--unclamped 1e-4]

Exports blend_scenes/conference.blend (the add-on's export, indirect light
on, plain cuts) and renders, per VPL seed, a random subset of --pixels
pixels (the same for every render) with reference=True (every light and
VPL, one shadow ray each: the exact sums over the same VPLs):

    Y_c  the engine's clamp d_min (2% of the diagonal), no compensation
    Y_u  a clamp of --unclamped m (no clamp in effect), no compensation
    Y_k  the clamp and its compensation (the default rays per point)

and the same pixels with Lightcuts (the defaults; L_k, and L_0 without
compensation). With I = the VPLs' light of Y_u (RenderResult.indirect),
all means over the subset's pixels (luminance, Rec. 709):

    removed  = mean(Y_u - Y_c) / mean(I)      the clamp's removed energy
    put back = mean(Y_k - Y_c) / mean(I)      the compensation's estimate (exact cuts)
    missing  = removed - put back             still missing after compensation
    Lightcuts' put back = mean(L_k - L_0) / mean(I)

each with its standard error over the pixels (the compensation's rays and
the heavy-tailed unclamped sum are per pixel).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=int, default=25)
    parser.add_argument("--pixels", type=int, default=400)
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--unclamped", type=float, default=1e-4, help="the 'no clamp' distance in metres")
    args = parser.parse_args(argv)
    import bpy
    from lightcuts_addon import register
    register()
    from lightcuts_addon.engine import make_settings
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import render
    from lightcuts_core.shading import LUMINANCE64
    from tools.bench.gi import DEFAULT_BLEND, open_scene

    scene = open_scene(DEFAULT_BLEND, args.scale)
    scene.lightcuts.use_indirect = True
    scene.lightcuts.use_visibility_grid = False
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), scene.lightcuts)
    base = dataclasses.replace(make_settings(scene.lightcuts), processes=False, threads=args.threads)
    w, h = exported.scene.width, exported.scene.height
    rng = np.random.default_rng(12345)
    flat = rng.choice(w * h, size=min(args.pixels, w * h), replace=False)
    px = np.stack([flat % w, flat // w], axis=1).astype(np.int64)       # (Q,2) (x, y)
    print(f"clamp_removed: {w} x {h}, {len(px)} pixels, default compensation {base.vpl_compensation} rays", flush=True)

    def run(label, **kw):
        settings = dataclasses.replace(base, **kw)
        t0 = time.perf_counter()
        renderer = render.Renderer(exported.scene, threads=args.threads, seed=0)
        try:
            res = renderer.render(settings, pixels=px)
        finally:
            renderer.close()
        y = res.radiance.astype(np.float64)[px[:, 1], px[:, 0]] @ LUMINANCE64          # (Q,)
        ind = None if res.indirect is None else res.indirect.astype(np.float64)[px[:, 1], px[:, 0]] @ LUMINANCE64
        print(f"  {label}: {res.stats.vpls} VPLs, clamp {res.stats.vpl_clamp:.4f} m, {time.perf_counter() - t0:.0f} s, "
              f"mean {y.mean():.5f}", flush=True)
        return y, ind

    def share(d, i_mean):
        return 100 * d.mean() / i_mean, 100 * d.std(ddof=1) / math.sqrt(d.size) / i_mean

    pooled = []
    for seed in (int(s) for s in args.seeds.split(",")):
        y_c, _ = run(f"seed {seed} exact, clamp, no compensation", seed=seed, reference=True, vpl_compensation=0)
        y_u, i_u = run(f"seed {seed} exact, clamp {args.unclamped:g} m", seed=seed, reference=True,
                       vpl_compensation=0, vpl_clamp=args.unclamped)
        y_k, _ = run(f"seed {seed} exact, clamp, compensated", seed=seed, reference=True)
        l_k, _ = run(f"seed {seed} Lightcuts, compensated", seed=seed)
        l_0, _ = run(f"seed {seed} Lightcuts, no compensation", seed=seed, vpl_compensation=0)
        im = i_u.mean()
        rem, put, miss, lput = (share(d, im) for d in (y_u - y_c, y_k - y_c, y_u - y_k, l_k - l_0))
        print(f"seed {seed}: indirect light {im / y_u.mean():.3f} of the pixels' light; clamp removes "
              f"{rem[0]:.2f} +- {rem[1]:.2f}% of it, the compensation (exact cuts) puts back {put[0]:.2f} +- {put[1]:.2f}%, "
              f"missing {miss[0]:+.2f} +- {miss[1]:.2f}%; Lightcuts' compensation puts back {lput[0]:.2f} +- {lput[1]:.2f}%",
              flush=True)
        pooled.append((y_u - y_c, y_k - y_c, y_u - y_k, l_k - l_0, i_u))
    if len(pooled) > 1:
        d = [np.concatenate(p) for p in zip(*pooled)]
        im = d[4].mean()
        rem, put, miss, lput = (share(x, im) for x in d[:4])
        print(f"all {len(pooled)} seeds ({d[0].size} pixel-renders): clamp removes {rem[0]:.2f} +- {rem[1]:.2f}% of the "
              f"indirect light, the compensation (exact cuts) puts back {put[0]:.2f} +- {put[1]:.2f}%, missing "
              f"{miss[0]:+.2f} +- {miss[1]:.2f}%; Lightcuts' compensation puts back {lput[0]:.2f} +- {lput[1]:.2f}%")


if __name__ == "__main__":
    main()
