"""Where Lightcuts' GI noise comes from: the VPLs' draw or the clamp
compensation's rays, apart, and where each sits in the image.

    .venv/bin/python -m tools.bench.gi_decompose --ref EXR --ref-noise E [--scale 25]
        [--seeds 3] [--set "key=value ..."] [--kept N] [--save DIR]

Exports blend_scenes/conference.blend once (the add-on's export: the area
lights' samples fixed) and renders it in this process, one thread, with
indirect light: n = --seeds renders that change only the compensation
rays' seed (the VPLs of seed 0), n - 1 more that change only the VPLs'
seed (the compensation and the light forest's seed 0: a tree over other
VPLs has other representatives, so the VPLs' part holds the cuts'
structured error over them), and n - 1 that change only the light
forest's seed (the same VPLs and rays: the representatives of every
cluster, direct and indirect, drawn again). With Y(j, i, t) the image
of compensation seed j, VPL seed i and forest seed t (luminance), all
relative to the reference's mean:

    sigma_comp^2 = mean_pixels var_j Y(j, 0, 0)       (ddof 1)
    sigma_vpl^2  = mean_pixels var_i Y(0, i, 0)
    sigma_rep^2  = mean_pixels var_t Y(0, 0, t)
    sigma^2 (a render with another seed) ~ sigma_comp^2 + sigma_vpl^2

Each part's RMS over s x s-pixel block means (independent pixels fall as
1 / s), the share held by the noisiest 10% of the pixels, and by region:
the pixels with compensation points (their share of the image's
compensation light above 5% of the pixel's light) and the rest. Then the
mean of all 3n - 2 images against --ref: its bias and a systematic RMS
(the mean's RMSE^2 minus the noise left in it, approximated as
(sigma_comp^2 + sigma_vpl^2) / (3n - 2), minus the reference's: seed 0
weighs more, so it is an upper estimate; gi.py --seeds gives the
systematic part over independent renders).
--set applies RenderSettings fields to every render (e.g. "error=0.01");
--kept N sets clamp_compensation.KEPT_POINTS (0: every hit kept, the
estimator before session 16).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

import numpy as np

from tools.bench.gi import DEFAULT_BLEND, open_scene


def _settings(base, text):
    for item in (text or "").split():
        key, value = item.split("=")
        kind = type(getattr(base, key))
        base = dataclasses.replace(base, **{key: value in ("1", "true", "True") if kind is bool else kind(value)})
    return base


def _block_rms(x, s):
    """RMS of the s x s block means of x (H, W)."""
    h, w = x.shape
    hh, ww = h // s * s, w // s * s
    return float(np.sqrt((x[:hh, :ww].reshape(hh // s, s, ww // s, s).mean(axis=(1, 3)) ** 2).mean()))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blend", default=DEFAULT_BLEND)
    parser.add_argument("--scale", type=int, default=25)
    parser.add_argument("--ref", required=True)
    parser.add_argument("--ref-noise", type=float, default=0.0)
    parser.add_argument("--seeds", type=int, default=3, help="renders per part (>= 2)")
    parser.add_argument("--set", default="", help='RenderSettings fields for every render, "key=value ..."')
    parser.add_argument("--kept", type=int, default=None,
                        help="clamp_compensation.KEPT_POINTS (0: every hit; default: the module's)")
    parser.add_argument("--save", default=None, help="directory for the per-pixel maps (.npy)")
    args = parser.parse_args(argv)
    import bpy
    from lightcuts_addon import register
    register()
    from lightcuts_addon.engine import make_settings
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import clamp_compensation, render
    from lightcuts_core.shading import LUMINANCE64
    from tools.bench.cycles_reference import read_rgb

    if args.kept is not None:
        clamp_compensation.KEPT_POINTS = args.kept or None
    comp_seed = {"value": None}
    inner = render.compensate

    def compensate(*a, **kw):            # the compensation's rays of their own seed
        if comp_seed["value"] is not None:
            if len(a) >= 10:                 # (paths, ..., sample_key, seed): render.py's call
                a = a[:9] + (comp_seed["value"],) + a[10:]
            else:
                kw = dict(kw, seed=comp_seed["value"])
        return inner(*a, **kw)
    render.compensate = compensate

    scene = open_scene(args.blend, args.scale)
    scene.lightcuts.use_indirect = True
    scene.lightcuts.use_visibility_grid = False
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), scene.lightcuts)
    base = _settings(dataclasses.replace(make_settings(scene.lightcuts), processes=False, threads=1), args.set)
    yr = read_rgb(args.ref).astype(np.float64) @ LUMINANCE64
    m = yr.mean()
    print(f"gi_decompose: {exported.scene.width} x {exported.scene.height}, one thread, settings {args.set!r}, "
          f"compensation points kept per point {getattr(clamp_compensation, 'KEPT_POINTS', None) or 'all'}")

    def run(vpl_seed, cseed, forest_seed=0):
        comp_seed["value"] = cseed
        settings = dataclasses.replace(base, seed=vpl_seed)
        c0 = time.process_time()
        renderer = render.Renderer(exported.scene, threads=1, seed=forest_seed)
        try:
            res = renderer.render(settings)
        finally:
            renderer.close()
        cpu = time.process_time() - c0
        y = res.radiance.astype(np.float64) @ LUMINANCE64
        e = math.sqrt(max(float(np.mean((y - yr) ** 2)) / m ** 2 - args.ref_noise ** 2, 0.0))
        print(f"  VPL seed {vpl_seed}, comp. seed {cseed}, forest seed {forest_seed}: cut {res.stats.cut_mean:.1f}, {cpu:.1f} CPU s, "
              f"RMSE corr. {100 * e:.2f}%, lum. {y.mean() / m:.4f}", flush=True)
        return y, res

    n = max(2, args.seeds)
    comp = [run(0, j)[0] for j in range(n)]
    vpl = [comp[0]] + [run(i, 0)[0] for i in range(1, n)]
    tree = [comp[0]] + [run(0, 0, i)[0] for i in range(1, n)]
    comp, vpl, tree = np.stack(comp), np.stack(vpl), np.stack(tree)
    var_c, var_v, var_t = comp.var(0, ddof=1), vpl.var(0, ddof=1), tree.var(0, ddof=1)
    # the pixels where the compensation's light matters: a render without it
    base_nc = dataclasses.replace(base, vpl_compensation=0, seed=0)
    renderer = render.Renderer(exported.scene, threads=1, seed=0)
    try:
        y0 = renderer.render(base_nc).radiance.astype(np.float64) @ LUMINANCE64
    finally:
        renderer.close()
    comp_share = (comp[0] - y0) / np.maximum(comp[0], 1e-12)
    region = comp_share > 0.05
    sc, sv, st = (math.sqrt(v.mean()) / m for v in (var_c, var_v, var_t))
    print(f"per-render noise: compensation rays {100 * sc:.2f}%, VPLs' draw (and their tree) {100 * sv:.2f}%, "
          f"both ~ {100 * math.hypot(sc, sv):.2f}%; the light forest's representatives alone (same VPLs) "
          f"{100 * st:.2f}%")
    for label, images in (("compensation", comp), ("VPLs", vpl), ("representatives", tree)):
        dev = (images - images.mean(0)) * math.sqrt(n / (n - 1))      # per render, unbiased in quadrature
        blocks = ", ".join(f"s={s} {100 * math.sqrt(np.mean([_block_rms(d, s) ** 2 for d in dev])) / m:.2f}%"
                           for s in (2, 4, 8, 20))
        var = images.var(0, ddof=1)
        v2 = np.sort(var.ravel())[::-1]
        print(f"  {label}: block means {blocks}; noisiest 10% of the pixels hold {v2[:v2.size // 10].sum() / v2.sum():.0%}; "
              f"pixels with >5% compensation light ({region.mean():.0%} of the pixels): "
              f"{100 * math.sqrt(var[region].mean()) / m:.2f}%, the rest {100 * math.sqrt(var[~region].mean()) / m:.2f}%")
    allimg = np.concatenate([comp, vpl[1:], tree[1:]])
    mean = allimg.mean(0)
    k = allimg.shape[0]
    left = (var_c.mean() + var_v.mean()) / k          # noise left in the mean of k renders (approx.)
    e2 = float(np.mean((mean - yr) ** 2))
    sys2 = e2 - left - (args.ref_noise * m) ** 2
    print(f"mean of {k} renders: lum. {mean.mean() / m:.4f} (bias {100 * (mean.mean() / m - 1):+.2f}%), "
          f"systematic {100 * math.sqrt(max(sys2, 0)) / m:.2f}% (RMSE of the mean {100 * math.sqrt(e2) / m:.2f}%); "
          f"compensation's share of the image {float((comp[0] - y0).sum() / comp[0].sum()):.3f}")
    err = mean - yr
    h, w = yr.shape
    for name, sl in (("top third", np.s_[:h // 3]), ("middle third", np.s_[h // 3:2 * h // 3]),
                     ("bottom third", np.s_[2 * h // 3:]), ("left quarter", np.s_[:, :w // 4]),
                     ("the rest", np.s_[:, w // 4:])):
        print(f"  {name:>12}: bias {100 * err[sl].mean() / m:+.2f}%, systematic RMS "
              f"{100 * math.sqrt(max(float(np.mean(err[sl] ** 2)) - left, 0)) / m:.2f}%, "
              f"{yr[sl].sum() / yr.sum():.0%} of the light")
    if args.save:
        os.makedirs(args.save, exist_ok=True)
        for name, arr in (("var_comp", var_c), ("var_vpl", var_v), ("mean_err", err), ("comp_share", comp_share)):
            np.save(os.path.join(args.save, name + ".npy"), arr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
