"""The indirect light's bias against Cycles on the conference, split into
the VPL model, the clamp after its compensation, and the cuts, with exact
sums over the same VPLs on a random subset of pixels.

    .venv/bin/python -m tools.bench.gi_bias_split --gi-ref EXR --direct-ref EXR
        [--scale 25] [--pixels 4000] [--seeds 0,1,2] [--threads 2] [--unclamped 1e-4]

--gi-ref: Cycles with 4 diffuse bounces (gi.py's converged reference at
the same scale, caustics off as the engine renders), --direct-ref: Cycles
with 0 bounces (gi_direct_split.py's). Cycles' indirect light at a pixel
is C_i = C_gi - C_d. Exports blend_scenes/conference.blend (the add-on's
export, indirect light on, plain cuts) and, per VPL seed, renders the
subset's pixels (RenderResult.indirect: the VPLs' light, the
compensation's included):

    E_u  exact sums (reference=True), a clamp of --unclamped m (no clamp in effect), no compensation
    E_c  exact sums, the engine's clamp d_min, no compensation
    E_k  exact sums, the clamp and its compensation (the defaults)
    L_0  Lightcuts, no compensation
    L_k  Lightcuts, the defaults

and once, with indirect light off, the exact direct light E_d and
Lightcuts' L_d. All shares are mean over the pixels (luminance, Rec. 709)
of a difference, over mean(C_i), +- one standard error over the
pixel-renders; the chain

    L_k - C_i = (E_u - C_i)            the VPL model (the particles' deposit, diffuse-only bounces)
              + (E_k - E_u)            the clamp after its compensation (exact cuts)
              + (L_0 - E_c)            the cuts' error over the clamped VPLs
              + ((L_k - L_0) - (E_k - E_c))   the cuts' error at the compensation points

holds term by term (each row is computed, the sum is printed beside the
direct measurement).

With --per-bounce 1,2,3 the VPL model is split by bounce instead (no other
render): for each limit k, Cycles with k diffuse bounces (gi.py's settings,
caustics off, --cycles-samples spp, one seed; the whole image's mean:
Cycles is unbiased, so a few samples per pixel give the mean) against the
exact unclamped VPL sums of the engine traced with k bounces at --seeds,
and Cycles at 0 bounces for the direct light; printed per limit and for
each bounce alone (k minus k - 1). Cycles' images are kept in
--cycles-dir and reused. C_i's own noise (the references' two seeds) is not
in the standard errors; the engine's VPL draw (the seed) is.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np


def share(d, scale):
    """(mean, standard error) of the (N,) differences d, in % of scale."""
    return 100 * d.mean() / scale, 100 * d.std(ddof=1) / math.sqrt(d.size) / scale


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gi-ref", required=True)
    parser.add_argument("--direct-ref", required=True)
    parser.add_argument("--scale", type=int, default=25)
    parser.add_argument("--pixels", type=int, default=4000)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--unclamped", type=float, default=1e-4, help="the 'no clamp' distance in metres")
    parser.add_argument("--set", action="append", default=[],
                        help="NAME=VALUE of lightcuts_core.settings.Settings for every render (e.g. vpl_count=64000)")
    parser.add_argument("--no-exact-compensation", action="store_true",
                        help="skip E_k (the slowest render): the clamp and the compensation's cuts reported together, "
                             "L_k - L_0 - (E_u - E_c)")
    parser.add_argument("--per-bounce", default=None, help="bounce limits k, e.g. 1,2,3: the VPL model per bounce")
    parser.add_argument("--cycles-samples", type=int, default=256)
    parser.add_argument("--cycles-dir", default="/tmp/gi_bias_split_cycles")
    args = parser.parse_args(argv)
    import bpy
    from lightcuts_addon import register
    register()
    from lightcuts_addon.engine import make_settings
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import render
    from lightcuts_core.shading import LUMINANCE64
    from tools.bench.gi import DEFAULT_BLEND, open_scene, read_rgb

    scene = open_scene(DEFAULT_BLEND, args.scale)
    scene.lightcuts.use_indirect = True
    scene.lightcuts.use_visibility_grid = False
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), scene.lightcuts)
    base = dataclasses.replace(make_settings(scene.lightcuts), processes=False, threads=args.threads)
    for item in args.set:
        name, value = item.split("=", 1)
        kind = type(getattr(base, name))
        base = dataclasses.replace(base, **{name: (value.lower() in ("1", "true")) if kind is bool else kind(value)})
    w, h = exported.scene.width, exported.scene.height
    rng = np.random.default_rng(12345)
    flat = rng.choice(w * h, size=min(args.pixels, w * h), replace=False)
    px = np.stack([flat % w, flat // w], axis=1).astype(np.int64)       # (Q,2) (x, y)
    c_gi = read_rgb(args.gi_ref).astype(np.float64) @ LUMINANCE64      # (H,W)
    c_d = read_rgb(args.direct_ref).astype(np.float64) @ LUMINANCE64
    assert c_gi.shape == (h, w) == c_d.shape, (c_gi.shape, c_d.shape, (h, w))
    print(f"gi_bias_split: {w} x {h}, {len(px)} pixels, compensation {base.vpl_compensation} rays, "
          f"settings {args.set or 'defaults'}", flush=True)

    def run(label, **kw):
        settings = dataclasses.replace(base, **kw)
        t0 = time.perf_counter()
        renderer = render.Renderer(exported.scene, threads=args.threads, seed=0)
        try:
            res = renderer.render(settings, pixels=px)
        finally:
            renderer.close()
        y = res.radiance.astype(np.float64)[px[:, 1], px[:, 0]] @ LUMINANCE64          # (Q,)
        ind = (np.zeros_like(y) if res.indirect is None
               else res.indirect.astype(np.float64)[px[:, 1], px[:, 0]] @ LUMINANCE64)
        print(f"  {label}: {res.stats.vpls} VPLs, clamp {res.stats.vpl_clamp:.4f} m, cut "
              f"{res.stats.cut_mean if hasattr(res.stats, 'cut_mean') else float('nan'):.1f}, "
              f"{time.perf_counter() - t0:.0f} s, mean {y.mean():.5f}, indirect {ind.mean():.5f}", flush=True)
        return y, ind

    if args.per_bounce:
        return per_bounce(args, base, run, px, w, h)
    e_d, _ = run("exact, direct only", reference=True, indirect=False)
    l_d, _ = run("Lightcuts, direct only", indirect=False)
    # the references' rows: row 0 of the image the top in both (gi.py compares them so); check it
    top = c_gi[px[:, 1], px[:, 0]]
    flip = c_gi[h - 1 - px[:, 1], px[:, 0]]
    if np.corrcoef(flip, e_d)[0, 1] > np.corrcoef(top, e_d)[0, 1]:
        c_gi, c_d = c_gi[::-1], c_d[::-1]
        print("  (the references' rows flipped to the renders')")
    cg, cd = c_gi[px[:, 1], px[:, 0]], c_d[px[:, 1], px[:, 0]]
    ci = cg - cd
    print(f"Cycles at the pixels: GI {cg.mean():.5f}, direct {cd.mean():.5f}, indirect {ci.mean():.5f} "
          f"({ci.mean() / cg.mean():.3f} of GI); exact direct / Cycles' {e_d.mean() / cd.mean():.4f}, "
          f"Lightcuts direct / exact {l_d.mean() / e_d.mean():.4f}", flush=True)
    rows = {k: [] for k in ("model", "clamp", "cut0", "cutk", "total", "lk", "eu", "removed")}
    for seed in (int(s) for s in args.seeds.split(",")):
        _, eu = run(f"seed {seed} exact, clamp {args.unclamped:g} m", seed=seed, reference=True,
                    vpl_compensation=0, vpl_clamp=args.unclamped)
        _, ec = run(f"seed {seed} exact, clamp, no compensation", seed=seed, reference=True, vpl_compensation=0)
        if args.no_exact_compensation:
            ek = None
        else:
            _, ek = run(f"seed {seed} exact, clamp, compensated", seed=seed, reference=True)
        _, l0 = run(f"seed {seed} Lightcuts, no compensation", seed=seed, vpl_compensation=0)
        _, lk = run(f"seed {seed} Lightcuts, compensated", seed=seed)
        if ek is None:      # the clamp after compensation and the compensation's cuts in one term
            ek = eu
        parts = dict(model=eu - ci, clamp=ek - eu, cut0=l0 - ec, cutk=(lk - l0) - (ek - ec), total=lk - ci,
                     lk=lk, eu=eu, removed=eu - ec)
        s = ci.mean()
        print(f"seed {seed}, % of Cycles' indirect: VPL model {share(parts['model'], s)[0]:+.2f}, clamp after "
              f"compensation {share(parts['clamp'], s)[0]:+.2f} (removed {share(parts['removed'], s)[0]:.2f}), "
              f"cuts {share(parts['cut0'], s)[0]:+.2f}, cuts at the compensation points "
              f"{share(parts['cutk'], s)[0]:+.2f}; Lightcuts' indirect {share(parts['total'], s)[0]:+.2f}",
              flush=True)
        for k, v in parts.items():
            rows[k].append(v)
    s = ci.mean()
    n = len(rows["total"])
    print(f"\npooled over {n} seed(s), {n * len(px)} pixel-renders; % of Cycles' indirect light at the pixels "
          f"(+- one standard error):")
    for k, name in (("model", "VPL model: exact unclamped VPL sums - Cycles"),
                    ("clamp", "clamp after compensation: exact compensated - exact unclamped"),
                    ("cut0", "cuts over the clamped VPLs: Lightcuts - exact, no compensation"),
                    ("cutk", "cuts at the compensation points: Lightcuts' compensation - exact's"
                     + (" (with --no-exact-compensation: Lightcuts' compensation - the clamp's removed light)"
                        if args.no_exact_compensation else "")),
                    ("total", "Lightcuts' indirect - Cycles (the sum of the four)")):
        m, se = share(np.concatenate(rows[k]), s)
        print(f"  {name}: {m:+.2f} +- {se:.2f}%")
    if n > 1:
        eu_means = [100 * (v.mean() - s) / s for v in rows["eu"]]
        print(f"  VPL model per seed: " + " / ".join(f"{m:+.2f}" for m in eu_means) + "%")
    d = l_d - cd
    print(f"direct, % of Cycles' direct light at the pixels: Lightcuts - Cycles {share(d, cd.mean())[0]:+.2f} +- "
          f"{share(d, cd.mean())[1]:.2f}% (exact - Cycles {share(e_d - cd, cd.mean())[0]:+.2f}%)")


def per_bounce(args, base, run, px, w, h):
    """The VPL model per bounce limit (module docstring, --per-bounce)."""
    import os
    import types
    from lightcuts_core.shading import LUMINANCE64
    from tools.bench import gi
    from tools.bench.cycles_reference import read_rgb, write_rgb
    os.makedirs(args.cycles_dir, exist_ok=True)
    ns = types.SimpleNamespace(blend=gi.DEFAULT_BLEND, scale=args.scale, diffuse=False, threads=args.threads,
                               caustics="off", transparent="file", bounces=0)

    def cycles(k):
        """(H,W) luminance of Cycles at k diffuse bounces, row 0 at the top."""
        path = os.path.join(args.cycles_dir, f"cycles_b{k}_{args.cycles_samples}_s{args.scale}.exr")
        if not os.path.exists(path):
            ns.bounces = k
            img, seconds, _ = gi.render_cycles(ns, args.cycles_samples, 11, args.cycles_dir)
            write_rgb(path + ".tmp.exr", img, {"lightcuts:samples": args.cycles_samples})
            os.replace(path + ".tmp.exr", path)
            print(f"  Cycles {k} bounces, {args.cycles_samples} spp: {seconds:.0f} s", flush=True)
        return read_rgb(path).astype(np.float64) @ LUMINANCE64

    limits = [int(k) for k in args.per_bounce.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    c0 = cycles(0)
    e_d, _ = run("exact, direct only", reference=True, indirect=False)
    top, flip = c0[px[:, 1], px[:, 0]], c0[h - 1 - px[:, 1], px[:, 0]]
    flipped = np.corrcoef(flip, e_d)[0, 1] > np.corrcoef(top, e_d)[0, 1]
    at = (lambda img: (img[::-1] if flipped else img)[px[:, 1], px[:, 0]])
    print(f"exact direct / Cycles' at the pixels {e_d.mean() / at(c0).mean():.4f}; whole image: Cycles direct "
          f"{c0.mean():.5f}{' (rows flipped)' if flipped else ''}", flush=True)
    prev = None
    for k in limits:
        ck = cycles(k)
        ci_img, ci_px = ck.mean() - c0.mean(), (at(ck) - at(c0)).mean()
        eu = []
        for seed in seeds:
            _, ind = run(f"{k} bounces, seed {seed}, exact, clamp {args.unclamped:g} m", seed=seed, reference=True,
                         vpl_compensation=0, vpl_clamp=args.unclamped, indirect_bounces=k)
            eu.append(ind)
        eu = np.concatenate(eu)
        m, se = share(eu - np.tile(at(ck) - at(c0), len(seeds)), ci_px)
        print(f"{k} bounces: Cycles' indirect {ci_img / ck.mean():.3f} of its image (at the pixels {ci_px:.5f}, "
              f"whole image {ci_img:.5f}); exact unclamped VPL sums - Cycles: {m:+.2f} +- {se:.2f}% of Cycles' "
              f"indirect at the pixels", flush=True)
        if prev is not None:
            pk, peu, pci = prev
            d = eu.reshape(len(seeds), -1).mean(0) - peu.reshape(len(seeds), -1).mean(0)
            cb = (at(ck) - at(pk)).mean()
            print(f"  bounces {limits[limits.index(k) - 1] + 1}..{k} alone: engine / Cycles {d.mean() / cb:.4f} "
                  f"(Cycles' share {cb / ci_px:.3f} of its indirect at the pixels)", flush=True)
        prev = (ck, eu, ci_px)


if __name__ == "__main__":
    main()
