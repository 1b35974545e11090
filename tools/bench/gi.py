"""Global-illumination benchmark: Lightcuts with indirect light against Cycles with bounces.

    .venv/bin/python -m tools.bench.gi [--scale 50] [--samples 16,64,256]
        [--ref-samples 1024] [--diffuse] [--visibility-grid] [--cache DIR] [--blend FILE] [--save DIR]
        [--vpl-clamp M] [--compensation K] [--seeds 0,1] [--caustics on|off] [--transparent file|N]
        [--interleave R] [--ref-supersample K] [--variant "PROP=VALUE ..."]

On blend_scenes/conference.blend (24 area lights, Lightcuts light budget
4,000; 640 x 480 at --scale 100), all in one run:

1. Lightcuts direct only and with indirect light (``use_indirect``, the
   automatic VPL budget 8 x 4,000 = about 32,000 VPLs, 4 bounces, automatic
   clamp and its compensation of K rays per point unless --vpl-clamp /
   --compensation; plain cuts unless --visibility-grid): cut size, time,
   VPLs, the share of the VPLs' light the clamp removes (before its
   compensation);
2. a converged Cycles render with bounces (diffuse 4 = max bounces, glossy
   and transmission 0, transparent bounces the file's as the engine reads them
   (Blender's default 8; unless --transparent N: at 0 Cycles' lights absorb
   the bounces that reach them), no clamping, pixel-centre Gaussian 0.01 px filter as
   the Lightcuts engine's 1 sample per pixel, no denoising or adaptive
   sampling, CPU; Reflective and Refractive Caustics on, Cycles' default,
   unless --caustics off, the setting the engine renders as:
   addon/export/light_paths.py): two seeds of --ref-samples/2 each, averaged; cached in
   --cache (default: a directory in the system's temp dir, not in the
   repository) and reused while the .blend's content (its sha256, not its
   path or time), the scale,
   the samples, the bounces, the caustics, the transparent bounces and the
   supersampling stay the same;
3. Cycles with the same settings over a sweep of sample counts (another
   seed), each timed, and the relative RMSE of every image against the
   converged render: sqrt(mean (Y - Y_ref)^2) / mean(Y_ref) on luminance
   (Rec. 709) over all pixels. The converged render's own noise (from its two
   seeds) is printed; "RMSE corrected" subtracts it in quadrature. Cycles'
   error is noise, so its RMSE falls as 1/sqrt(samples): the samples and time
   Cycles needs for the Lightcuts image's error are extrapolated from the
   sweep point of nearest error ("Cycles at equal error"), both for the
   corrected RMSE and for the mean relative error over the pixels brighter
   than 1% of the mean (the tests' measure, less dominated by a few pixels).
   How concentrated each image's error is: the share of the squared error
   held by its worst 1% and 0.1% of the pixels.

With --ref-supersample K (odd) Lightcuts' images are compared with a second
converged render at K x the resolution, each pixel's centre sub-pixel
(cycles_reference.centre_subpixels): Cycles' 0.01 px Gaussian still spreads
a pixel's samples over +-0.015 px, which blends both sides of a silhouette
passing that close to the pixel centre, where the engine's one ray sees one
side (about 1% of the conference's pixels at 160 x 120, docs/ACCURACY.md);
at K the spread is 0.015 / K px. Cycles' sweep, whose images have that
spread, stays measured against the 1x render: each renderer against the
converged image of its own pixel sample.

With --interleave R the CPU ratios are measured again from R more rounds,
each one Lightcuts GI render (the first seed) followed by one Cycles render
at each sweep point the equal-error figures extrapolate from; the smallest
CPU seconds of each side (over the rounds and the first timings) give the
"interleaved" ratios, steadier on a shared machine than one timing each
taken minutes apart (tools/bench/timers.py: best of, interleaved).

With --variant "PROP=VALUE ..." (repeatable; PROP a property of
scene.lightcuts, e.g. "vpl_budget=16000 vpl_compensation=8") Lightcuts' GI
is also rendered with those settings at every seed, and its errors, luminance
ratio, noise / systematic split and equal-error ratios are printed beside
the defaults'; with --interleave each round renders the defaults, then each
variant, then Cycles, so that old and new settings are timed in one run
against the same Cycles timings.

With --seeds s0,s1,... Lightcuts' GI image is rendered once per seed (the
engine's seed: the VPLs, the compensation's and the glossy rays' random
numbers) and its error split into noise and what stays the same whatever
the seed: the per-render noise sigma^2 = mean over the pixels of the
variance across the seeds (ddof 1), and the systematic part
e_sys^2 = RMSE(mean of the n images)^2 - sigma^2 / n - (reference noise)^2,
all relative to the mean of the reference. The table's row and the ratios
are the first seed's.

Times are wall-clock seconds of bpy.ops.render.render for Cycles (scene sync
and BVH included) and the engine's total for Lightcuts (export included) on
this machine's shared cores, and the process's CPU seconds (all threads) of
the same calls, steadier when other work shares the cores; for Lightcuts
plus the CPU seconds of its worker processes (stats "worker_cpu_seconds").
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import hashlib
import importlib
import json
import math
import os
import tempfile
import time

import bpy
import numpy as np

from lightcuts_core.shading import LUMINANCE64

from tools.bench.cycles_reference import (centre_subpixels, cycles_settings, file_content_hash, read_rgb, write_json,
                                          write_rgb)
from tools.bench.objscene import CREDIT

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_BLEND = os.path.normpath(os.path.join(HERE, "..", "..", "blend_scenes", "conference.blend"))
DEFAULT_CACHE = os.path.join(tempfile.gettempdir(), "lightcuts_bench_gi")


def mean_rel_err(img, ref):
    """Mean |Y - Y_ref| / Y_ref over the pixels brighter than 1% of the mean (as the tests)."""
    y, yr = img @ LUMINANCE64, ref @ LUMINANCE64
    mask = yr > 0.01 * yr.mean()
    return float(np.mean(np.abs(y[mask] - yr[mask]) / yr[mask]))


def rel_rmse(img, ref):
    """sqrt(mean (Y - Y_ref)^2) / mean(Y_ref), luminance, all pixels."""
    y, yr = img @ LUMINANCE64, ref @ LUMINANCE64
    return float(np.sqrt(np.mean((y - yr) ** 2)) / yr.mean())


def error_concentration(img, ref, fraction=0.01):
    """Share of the summed squared luminance error (Y - Y_ref)^2 held by
    the ``fraction`` of the pixels with the largest squared error."""
    e2 = np.sort(((img - ref) @ LUMINANCE64).ravel() ** 2)[::-1]
    k = max(1, int(round(fraction * e2.size)))
    return float(e2[:k].sum() / max(e2.sum(), 1e-300))


def cycles_at_equal_error(rows, lc_err, col):
    """Cycles' samples and times for the error lc_err, from a sweep rows of
    (spp, seconds, ..., cpu seconds at index 5) with its errors in column
    col: Cycles' error is noise, ~ 1/sqrt(spp), so from the sweep point of
    nearest error n_eq = n (e_n / lc_err)^2, its times scaled by n_eq / n
    (that point's fixed costs included). (n, n_eq, seconds, cpu seconds), or
    None without a usable point."""
    usable = [r for r in rows if r[col] > 0]
    if lc_err <= 0 or not usable:
        return None
    best = min(usable, key=lambda r: abs(math.log(r[col] / lc_err)))
    n, seconds = best[0], best[1]
    n_eq = n * (best[col] / lc_err) ** 2
    return n, n_eq, seconds * n_eq / n, best[5] * n_eq / n


def make_diffuse():
    """Every Principled BSDF purely Lambertian (Metallic, Specular IOR Level,
    Coat, Sheen, Transmission, Diffuse Roughness 0; Alpha 1): Cycles and the Lightcuts exporter then model the same
    diffuse scene (rho_d = Base Color)."""
    for mat in bpy.data.materials:
        if mat.node_tree is None:
            continue
        for node in mat.node_tree.nodes:
            if node.bl_idname == "ShaderNodeBsdfPrincipled":
                for name in ("Metallic", "Specular IOR Level", "Coat Weight", "Sheen Weight", "Diffuse Roughness",
                             "Transmission Weight"):
                    if name in node.inputs:
                        node.inputs[name].default_value = 0.0
                if "Alpha" in node.inputs:
                    node.inputs["Alpha"].default_value = 1.0     # window glass: opaque, as Lightcuts


def open_scene(blend, scale, diffuse=False):
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    if diffuse:
        make_diffuse()
    scene.render.resolution_percentage = int(scale)
    scene.render.use_border = False
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    s = scene.render.image_settings
    if hasattr(s, "media_type"):
        s.media_type = "IMAGE"       # before the file format (Blender 5.0)
    s.file_format = "OPEN_EXR"
    s.color_depth = "32"
    return scene


def render_cycles(args, samples, seed, tmp, supersample=1):
    """(image, wall s, CPU s) of Cycles at ``samples`` spp; at supersample k
    (odd) rendered at k x the resolution and each pixel's centre sub-pixel
    kept (cycles_reference.centre_subpixels), the times of the whole render."""
    scene = open_scene(args.blend, args.scale * supersample, args.diffuse)
    cycles_settings(scene, samples, seed, args.threads, diffuse_bounces=args.bounces,
                    transparent_bounces=transparent_bounces(args, scene))
    if args.caustics == "off":       # as the engine renders (addon/export/light_paths.py)
        scene.cycles.caustics_reflective = False
        scene.cycles.caustics_refractive = False
    scene.render.filepath = os.path.join(tmp, f"cycles_{samples}_{seed}{f'_x{supersample}' if supersample > 1 else ''}.exr")
    t0, c0 = time.perf_counter(), time.process_time()
    bpy.ops.render.render(write_still=True)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    return centre_subpixels(read_rgb(scene.render.filepath), supersample), elapsed, cpu


def transparent_bounces(args, scene):
    """Cycles' Light Paths > Transparent for the comparison: the file's (as
    the engine reads it, addon/engine.make_settings) unless --transparent N.
    Every light a bounce ray meets counts as a transparent bounce in Cycles
    (cycles_reference.cycles_settings), so at 0 the area lights absorb the
    bounces that reach them; the engine's VPLs pass through lights."""
    if args.transparent != "file":
        return int(args.transparent)
    return int(scene.cycles.transparent_max_bounces)


def parse_variant(text):
    """{property: value} of scene.lightcuts from "PROP=VALUE PROP=VALUE"
    (values as Python literals: ints, floats, True / False)."""
    props = {}
    for item in text.split():
        name, _, value = item.partition("=")
        if not value:
            raise ValueError(f"--variant: expected PROP=VALUE, got {item!r}")
        props[name] = ast.literal_eval(value)
    return props


def render_lightcuts(args, use_indirect, tmp, seed=None, props=None, tag=""):
    """(image, stats) of the Lightcuts engine; props: {property: value} of
    scene.lightcuts set last (a --variant), tag: added to the file name."""
    scene = open_scene(args.blend, args.scale, args.diffuse)
    scene.render.engine = "LIGHTCUTS"
    if seed is not None:
        scene.lightcuts.seed = int(seed)
    scene.lightcuts.use_indirect = bool(use_indirect)
    scene.lightcuts.indirect_bounces = int(args.bounces)
    scene.lightcuts.vpl_budget = int(args.vpl_budget)
    if args.vpl_clamp is not None:
        scene.lightcuts.vpl_clamp = float(args.vpl_clamp)
    if args.compensation is not None:
        scene.lightcuts.vpl_compensation = int(args.compensation)
    scene.lightcuts.use_visibility_grid = bool(args.visibility_grid)   # explicit: plain cuts by default
    for key, value in (props or {}).items():
        if not hasattr(scene.lightcuts, key):
            raise ValueError(f"--variant: scene.lightcuts has no property {key!r}")
        setattr(scene.lightcuts, key, value)
    name = (f"gi{tag}{'' if seed is None else f'_seed{seed}'}" if use_indirect else "direct")
    scene.render.filepath = os.path.join(tmp, f"lightcuts_{name}.exr")
    img, stats, _ = timed_engine_render(scene)
    stats["light_budget"] = int(scene.lightcuts.light_budget)
    return img, stats


def timed_engine_render(scene):
    """bpy.ops.render.render(write_still=True) with the Lightcuts engine:
    (RGB image, the render's stats plus time_wall and time_cpu, the engine's
    LAST_RENDER record). time_cpu: Blender's process and the worker
    processes (Cycles renders in Blender's process)."""
    engine = importlib.import_module("lightcuts_addon.engine")
    t0, c0 = time.perf_counter(), time.process_time()
    bpy.ops.render.render(write_still=True)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    record = engine.LAST_RENDER
    if record.get("error"):
        raise RuntimeError(f"Lightcuts render failed: {record['error']}")
    stats = record["stats"].as_dict()   # (a flat dict: the figures this benchmark prints and saves)
    stats.update({f"time_{k}": v for k, v in dataclasses.asdict(record["times"]).items()})
    stats["time_wall"] = elapsed
    stats["time_cpu"] = cpu + float(stats.get("worker_cpu_seconds", 0.0))
    return read_rgb(scene.render.filepath), stats, record


def reference_key(args, transparent, samples, supersample=1) -> tuple[str, str]:
    """(key, cache file) of the converged Cycles render: the .blend's
    content (sha256; not its path or time: an edited file is a new
    reference, a moved one the same) and every setting the render reads."""
    key = json.dumps(["sha256 " + file_content_hash(args.blend), args.scale,
                      int(samples), args.bounces, bpy.app.version_string, bool(args.diffuse)]
                     + (["caustics off"] if args.caustics == "off" else [])
                     + ([f"transparent {transparent}"] if transparent else [])
                     + ([f"supersample {supersample}"] if supersample > 1 else []))
    digest = hashlib.sha1(key.encode()).hexdigest()[:12]
    return key, os.path.join(args.cache, f"cycles_ref_{digest}.exr")


def converged_reference(args, tmp, supersample=1, samples=None):
    """(image, noise estimate, seconds, cached) of the two-seed converged
    Cycles render; at supersample k > 1 (odd) each pixel's centre sub-pixel
    of renders at k x the resolution (render_cycles), the pixel-centre
    sample the Lightcuts engine takes within 0.015 / k px. samples: the
    two seeds' total (default args.ref_samples)."""
    samples = int(args.ref_samples if samples is None else samples)
    transparent = transparent_bounces(args, open_scene(args.blend, args.scale, args.diffuse))
    key, path = reference_key(args, transparent, samples, supersample)
    os.makedirs(args.cache, exist_ok=True)
    meta_path = path[:-4] + ".json"
    if os.path.exists(path) and os.path.exists(meta_path):
        with open(meta_path) as fh:
            meta = json.load(fh)
        return read_rgb(path), meta["noise"], meta["seconds"], True
    half = samples // 2
    a, ta, _ = render_cycles(args, half, 1, tmp, supersample)
    b, tb, _ = render_cycles(args, half, 2, tmp, supersample)
    ref = 0.5 * (a + b)
    # the half-difference of two independent renders has the noise of their mean
    noise = rel_rmse(0.5 * (a - b) + ref, ref)
    write_rgb(path, ref, {"lightcuts:samples": samples, "lightcuts:noise_rel_rmse": noise})
    write_json(meta_path, {"key": key, "noise": noise, "seconds": ta + tb})
    return ref, noise, ta + tb, False


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blend", default=DEFAULT_BLEND)
    parser.add_argument("--scale", type=int, default=100,
                        help="resolution percentage of the 640 x 480 frame (50 = 320 x 240)")
    parser.add_argument("--samples", default="16,64,256", help="Cycles sample counts of the sweep")
    parser.add_argument("--ref-samples", type=int, default=1024,
                        help="samples of the converged Cycles render (two seeds of half each)")
    parser.add_argument("--bounces", type=int, default=4, help="diffuse bounces (both renderers)")
    parser.add_argument("--vpl-budget", type=int, default=0, help="Lightcuts VPL budget (0 = auto)")
    parser.add_argument("--vpl-clamp", type=float, default=None,
                        help="Lightcuts' VPL clamp distance in metres (default: the engine's, 2%% of the diagonal)")
    parser.add_argument("--compensation", type=int, default=None,
                        help="Lightcuts' clamp compensation rays per point (default: the engine's)")
    parser.add_argument("--threads", type=int, default=2, help="Cycles render threads")
    parser.add_argument("--visibility-grid", action="store_true",
                        help="Lightcuts with the visibility grid (default: plain cuts, no cached preprocess)")
    parser.add_argument("--cache", default=DEFAULT_CACHE, help="where the converged render is kept")
    parser.add_argument("--diffuse", action="store_true",
                        help="make every material purely diffuse (both renderers): GI without the glossy model")
    parser.add_argument("--caustics", choices=("on", "off"), default="on",
                        help="Cycles' Reflective and Refractive Caustics (default on, Cycles' default; the engine "
                             "renders as off)")
    parser.add_argument("--transparent", default="file",
                        help="Cycles' Transparent bounces: 'file' (default: the .blend's, as the engine reads it) "
                             "or a number; at 0 Cycles' lights absorb the diffuse bounces that reach them")
    parser.add_argument("--ref-supersample", type=int, default=1,
                        help="Lightcuts' converged reference rendered at this odd factor of the resolution, each "
                             "pixel's centre sub-pixel kept (Cycles' samples spread over +-0.015 px / factor); "
                             "Cycles' sweep still against the 1x reference (default 1: both against the 1x one)")
    parser.add_argument("--ref-supersample-samples", type=int, default=None,
                        help="samples of the --ref-supersample reference (two seeds of half each; default "
                             "--ref-samples)")
    parser.add_argument("--save", default=None, help="directory to keep every image in (EXR)")
    parser.add_argument("--interleave", type=int, default=0,
                        help="rounds of Lightcuts GI (first seed) and Cycles at the sweep points the ratios use, "
                             "alternated; the ratios again from the smallest CPU seconds of each (0: off)")
    parser.add_argument("--seeds", default=None,
                        help="Lightcuts GI at each of these seeds (e.g. 0,1): its error split into noise and "
                             "systematic (default: one render at the scene's seed)")
    parser.add_argument("--variant", action="append", default=[],
                        help="Lightcuts GI also with these scene.lightcuts settings, 'PROP=VALUE ...' (repeatable)")
    args = parser.parse_args(argv)
    variants = [(text, parse_variant(text)) for text in args.variant]
    sweep = [int(s) for s in args.samples.split(",") if s.strip()]
    if args.ref_supersample < 1 or args.ref_supersample % 2 == 0:
        parser.error("--ref-supersample must be odd")
    if not os.path.exists(args.blend):
        parser.error(f"{args.blend} not found (pass --blend)")
    from lightcuts_addon import register
    register()

    w, h = (int(round(d * args.scale / 100)) for d in (640, 480))
    print(f"bench_gi: {os.path.basename(args.blend)} at {w} x {h} (--scale {args.scale}% of 640 x 480), "
          f"{args.bounces} diffuse bounces, Lightcuts {'with' if args.visibility_grid else 'without'} "
          f"the visibility grid, materials "
          f"{'made purely diffuse (--diffuse)' if args.diffuse else 'as in the file'}, Cycles' caustics "
          f"{args.caustics}, transparent bounces {args.transparent}. {CREDIT}.", flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        tmp = args.save or scratch
        if args.save:
            os.makedirs(args.save, exist_ok=True)
        direct_img, direct = render_lightcuts(args, False, tmp)
        print(f"  lightcuts direct: {direct['lights']:,} lights, cut {direct['cut_mean']:.1f}, "
              f"{direct['time_blender_total']:.1f} s", flush=True)
        seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else [None]
        gi_runs = []
        for seed in seeds:
            gi_img, gi = render_lightcuts(args, True, tmp, seed)
            gi_runs.append((seed, gi_img, gi))
            print(f"  lightcuts GI{'' if seed is None else f' seed {seed}'}: {gi['lights_direct']:,} lights + "
                  f"{gi['vpls']:,} VPLs, cut {gi['cut_mean']:.1f}, {gi['time_blender_total']:.1f} s, "
                  f"{gi['time_cpu']:.1f} CPU s (VPLs {gi.get('time_vpl_generation', 0):.1f} s), clamp "
                  f"{gi['vpl_clamp']:.3f} m removes {100 * gi['vpl_clamped_energy']:.2f}% of the VPLs' light",
                  flush=True)
        variant_runs = []
        for vi, (text, props) in enumerate(variants):
            runs = []
            for seed in seeds:
                img, st = render_lightcuts(args, True, tmp, seed, props, tag=f"_v{vi}")
                runs.append((seed, img, st))
                print(f"  lightcuts GI [{text}]{'' if seed is None else f' seed {seed}'}: {st['vpls']:,} VPLs, "
                      f"cut {st['cut_mean']:.1f}, {st['time_cpu']:.1f} CPU s", flush=True)
            variant_runs.append((text, props, runs))
        _, gi_img, gi = gi_runs[0]
        # Cycles' sweep against the converged render of its own pixel (samples over +-0.015 px),
        # Lightcuts' one ray at the pixel centre against the --ref-supersample reference's
        ref_c, ref_noise_c, ref_seconds, cached = converged_reference(args, tmp)
        if args.save:
            write_rgb(os.path.join(args.save, "cycles_converged.exr"), ref_c)
        print(f"  cycles converged: {args.ref_samples} spp (2 seeds), noise (relative RMSE) "
              f"{100 * ref_noise_c:.2f}%, {ref_seconds:.0f} s{' (cached)' if cached else ''}", flush=True)
        ref, ref_noise = ref_c, ref_noise_c
        if args.ref_supersample > 1:
            ref, ref_noise, ss_seconds, ss_cached = converged_reference(args, tmp, args.ref_supersample,
                                                                        args.ref_supersample_samples)
            if args.save:
                write_rgb(os.path.join(args.save, f"cycles_converged_x{args.ref_supersample}.exr"), ref)
            print(f"  cycles converged at {args.ref_supersample}x, centre sub-pixels (Lightcuts' reference), "
                  f"{args.ref_supersample_samples or args.ref_samples} spp (2 seeds): noise "
                  f"{100 * ref_noise:.2f}%, {ss_seconds:.0f} s{' (cached)' if ss_cached else ''}; against the 1x one: "
                  f"relative RMSE {100 * rel_rmse(ref, ref_c):.2f}%", flush=True)
        rows, concentration = [], []
        for n in sweep:
            img, seconds, cpu = render_cycles(args, n, 3, tmp)
            e = rel_rmse(img, ref_c)
            concentration.append((n, error_concentration(img, ref_c), error_concentration(img, ref_c, 0.001)))
            rows.append((n, seconds, e, math.sqrt(max(e * e - ref_noise_c ** 2, 0.0)), mean_rel_err(img, ref_c), cpu))
            print(f"  cycles {n} spp: {seconds:.1f} s ({cpu:.1f} CPU s), relative RMSE {100 * e:.2f}%", flush=True)

    def corrected(e):
        return math.sqrt(max(e * e - ref_noise ** 2, 0.0))

    e_gi, e_direct = rel_rmse(gi_img, ref), rel_rmse(direct_img, ref)
    y_ratio = float((gi_img @ LUMINANCE64).sum() / (ref @ LUMINANCE64).sum())
    print()
    print(f"Conference room{' (all diffuse)' if args.diffuse else ''}, {w} x {h}, against Cycles {args.ref_samples} spp with {args.bounces} diffuse "
          f"bounces (its own noise {100 * ref_noise:.2f}% relative RMSE):")
    print()
    print("| render | lights | cut | time | CPU time | relative RMSE | RMSE corrected | mean rel. error |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    print(f"| Lightcuts direct only | {direct['lights']:,} | {direct['cut_mean']:.1f} | "
          f"{direct['time_blender_total']:.1f} s | {direct['time_cpu']:.1f} s | {100 * e_direct:.1f}% | "
          f"{100 * corrected(e_direct):.1f}% | {100 * mean_rel_err(direct_img, ref):.1f}% |")
    print(f"| Lightcuts + indirect | {gi['lights_direct']:,} + {gi['vpls']:,} VPLs | {gi['cut_mean']:.1f} | "
          f"{gi['time_blender_total']:.1f} s | {gi['time_cpu']:.1f} s | {100 * e_gi:.2f}% | "
          f"{100 * corrected(e_gi):.2f}% | {100 * mean_rel_err(gi_img, ref):.2f}% |")
    for n, seconds, e, ec, m, cpu in rows:
        print(f"| Cycles {n} spp | | | {seconds:.1f} s | {cpu:.1f} s | {100 * e:.2f}% | {100 * ec:.2f}% | "
              f"{100 * m:.2f}% |")
    print()
    print(f"Indirect light: lights x{gi['lights'] / direct['lights']:.1f}, cut "
          f"x{gi['cut_mean'] / direct['cut_mean']:.2f}, time x{gi['time_blender_total'] / direct['time_blender_total']:.2f}; "
          f"clamp {gi['vpl_clamp']:.3f} m removes {100 * gi['vpl_clamped_energy']:.2f}% of the VPLs' light; "
          f"Lightcuts GI / Cycles luminance {y_ratio:.3f}.")
    print(f"Squared error held by the worst 1% / 0.1% of the pixels: Lightcuts GI "
          f"{100 * error_concentration(gi_img, ref):.0f}% / {100 * error_concentration(gi_img, ref, 0.001):.0f}%"
          + "".join(f", Cycles {n} spp {100 * c1:.0f}% / {100 * c01:.0f}%" for n, c1, c01 in concentration) + ".")
    errors = {"relative RMSE, corrected": corrected(e_gi), "mean relative error": mean_rel_err(gi_img, ref)}
    if ref is not ref_c:     # the same run against the 1x reference, for comparison
        def corrected_c(e):
            return math.sqrt(max(e * e - ref_noise_c ** 2, 0.0))
        errors.update({"relative RMSE, corrected, against the 1x reference": corrected_c(rel_rmse(gi_img, ref_c)),
                       "mean relative error, against the 1x reference": mean_rel_err(gi_img, ref_c)})
    if rows:
        for label, lc_err in errors.items():
            col = 3 if "RMSE" in label else 4
            eq = cycles_at_equal_error(rows, lc_err, col)
            if eq is None:
                continue
            n, n_eq, t_eq, cpu_eq = eq
            print(f"Cycles at equal error ({label} {100 * lc_err:.2f}%): {n_eq:.0f} spp (from {n} spp), about "
                  f"{t_eq:.1f} s / {cpu_eq:.1f} CPU s against Lightcuts' {gi['time_blender_total']:.1f} s / "
                  f"{gi['time_cpu']:.1f} CPU s: Cycles takes x{t_eq / gi['time_blender_total']:.2f} "
                  f"(CPU x{cpu_eq / gi['time_cpu']:.2f}).")
    configs = [("defaults", None, gi_runs, errors)]
    for text, props, runs in variant_runs:
        img = runs[0][1]
        v_errors = {"relative RMSE, corrected": corrected(rel_rmse(img, ref)), "mean relative error": mean_rel_err(img, ref)}
        if ref is not ref_c:
            v_errors.update({"relative RMSE, corrected, against the 1x reference": corrected_c(rel_rmse(img, ref_c)),
                             "mean relative error, against the 1x reference": mean_rel_err(img, ref_c)})
        configs.append((text, props, runs, v_errors))
    if variant_runs:
        print()
        print("| Lightcuts GI | cut (first seed) | CPU s (first seed) | RMSE corr. per seed | mean rel. per seed | "
              "lum. / Cycles per seed, their mean |")
        print("|---|---:|---:|---:|---:|---:|")
        yref = float((ref @ LUMINANCE64).sum())
        for text, _, runs, _ in configs:
            lums = [float((img @ LUMINANCE64).sum()) / yref for _, img, _ in runs]
            print(f"| {text} | {runs[0][2]['cut_mean']:.1f} | {runs[0][2]['time_cpu']:.1f} | "
                  + " / ".join(f"{100 * corrected(rel_rmse(img, ref)):.2f}" for _, img, _ in runs) + "% | "
                  + " / ".join(f"{100 * mean_rel_err(img, ref):.2f}" for _, img, _ in runs) + "% | "
                  + " / ".join(f"{v:.4f}" for v in lums) + f", {np.mean(lums):.4f} |")
    if rows and args.interleave > 0:
        interleaved_ratios(args, rows, gi_runs[0][0], configs)
    for text, _, runs, _ in configs:
        if len(runs) > 1:
            if variant_runs:
                print(f"[{text}]")
            split_error(runs, ref, ref_noise, corrected)
            if ref is not ref_c:
                print("  against the 1x reference:")
                split_error(runs, ref_c, ref_noise_c, corrected_c)
    print(f"({CREDIT}.)")


def interleaved_ratios(args, rows, seed, configs):
    """Cycles' CPU at Lightcuts' errors over Lightcuts' CPU, from timings
    taken alternately (module docstring, --interleave): args.interleave
    rounds of one Lightcuts GI render at ``seed`` per configuration (the
    defaults, then each --variant) and one Cycles render at each sweep
    point the equal-error extrapolations use, the smallest CPU seconds of
    each (the sweep's and the GI renders' first timings included), so that
    a change of the machine's load touches every side alike. configs:
    [(label, scene.lightcuts props or None, [(seed, image, stats)], {error
    label: Lightcuts' error})]."""
    eqs = [{label: cycles_at_equal_error(rows, e, 3 if "RMSE" in label else 4) for label, e in errors.items()}
           for *_, errors in configs]
    points = sorted({eq[0] for per in eqs for eq in per.values() if eq is not None})
    cpu = {n: [r[5] for r in rows if r[0] == n] for n in points}
    lc = [[runs[0][2]["time_cpu"]] for _, _, runs, _ in configs]
    with tempfile.TemporaryDirectory() as scratch:
        for _ in range(args.interleave):
            for i, (_, props, _, _) in enumerate(configs):
                _, st = render_lightcuts(args, True, scratch, seed, props, tag=f"_v{i}")
                lc[i].append(st["time_cpu"])
            for n in points:
                cpu[n].append(render_cycles(args, n, 3, scratch)[2])
    print(f"Interleaved ({args.interleave} more rounds; smallest CPU s): "
          + ", ".join(f"Lightcuts GI{'' if len(configs) == 1 else f' [{c[0]}]'} {min(t):.1f} "
                      f"(all: {', '.join(f'{x:.1f}' for x in t)})" for c, t in zip(configs, lc))
          + "".join(f", Cycles {n} spp {min(cpu[n]):.1f} (all: {', '.join(f'{c:.1f}' for c in cpu[n])})"
                    for n in points) + ".")
    for (text, _, _, errors), per, t in zip(configs, eqs, lc):
        for label, eq in per.items():
            if eq is None:
                continue
            n, n_eq = eq[0], eq[1]
            print(f"Cycles at equal error ({label} {100 * errors[label]:.2f}%){'' if len(configs) == 1 else f' [{text}]'}, "
                  f"interleaved: {n_eq:.0f} spp x {min(cpu[n]) / n:.3f} CPU s per sample = "
                  f"{min(cpu[n]) * n_eq / n:.1f} CPU s against Lightcuts' {min(t):.1f}: CPU "
                  f"x{min(cpu[n]) * n_eq / n / min(t):.2f}.")


def split_error(gi_runs, ref, ref_noise, corrected):
    """Print each seed's error and the split of Lightcuts' error into the
    per-render noise and the systematic part (module docstring)."""
    yr = ref @ LUMINANCE64
    ys = np.stack([img @ LUMINANCE64 for _, img, _ in gi_runs])          # (n, H, W)
    n = ys.shape[0]
    sigma = math.sqrt(float(np.mean(np.var(ys, axis=0, ddof=1)))) / float(yr.mean())
    e_mean = rel_rmse(np.mean([img for _, img, _ in gi_runs], axis=0), ref)
    e_sys = math.sqrt(max(e_mean ** 2 - sigma ** 2 / n - ref_noise ** 2, 0.0))
    for seed, img, st in gi_runs:
        print(f"  seed {seed}: relative RMSE corrected {100 * corrected(rel_rmse(img, ref)):.2f}%, mean rel. error "
              f"{100 * mean_rel_err(img, ref):.2f}%, cut {st['cut_mean']:.1f}, {st['time_cpu']:.1f} CPU s")
    print(f"Lightcuts GI over {n} seeds: per-render noise {100 * sigma:.2f}%, the mean image's RMSE "
          f"{100 * e_mean:.2f}% (reference noise {100 * ref_noise:.2f}%): systematic {100 * e_sys:.2f}% "
          f"(relative to the reference's mean luminance).")


if __name__ == "__main__":
    main()
