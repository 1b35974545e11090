"""The textured interior against Cycles (issue 13's benchmark).

    .venv/bin/python tools/bench/bench_interior.py [--sizes 320x240,640x480]
        [--ref-samples 1024] [--sweep 16,64,256] [--cache DIR] [--threads 2]
        [--glossy-samples 0,4] [--pixel-threshold on,off]
        [--blur-glossy 0] [--lightcuts-blur-glossy B]

blend_scenes/interior.blend (blend_scenes/make_interior.py: a wood floor
with a normal map, a bump-mapped tiled wall, a glass door, a mirror, an
emissive TV picture, a baked Noise rug, 2,304 ceiling lamps, a dim world)
at each size, rendered with the settings of the matched tests (direct light
plus specular bounces, no diffuse bounces, pixel-centre sampling; the
file's own Light Paths limits for glossy, transmission and transparent
bounces, in both renderers: tests/addon/specular_scenes.cycles_settings_specular):

1. a converged Cycles reference: --ref-samples over two seeds (half each),
   cached in --cache (outside the repository) by the file's content, size,
   samples and Blender version; its own noise is printed (the mean relative error of
   the two-seed average, from the halves' difference: mean |a - b| / 2 / ref);
2. Lightcuts through the engine at its defaults (error 0.02, block cuts,
   visibility grid, worker processes; the time is the whole
   bpy.ops.render.render: bake, export, workers' start);
3. Cycles at each --sweep count (another seed), timed the same way.

--blur-glossy: Filter Glossy (Light Paths > Caustics) of both renderers
(default 0, off, as the matched tests; a reference at another value is
cached apart); --lightcuts-blur-glossy: Lightcuts' own (the setting
ignored: rendered at another value than Cycles').

--glossy-samples: Lightcuts once per value of its Glossy Samples (the glossy
bounce; 0: the rough glossy lobes lit by the lights alone); default: the
engine's. --pixel-threshold: each of those once per value,
RenderSettings.pixel_threshold on (secondary points against their share
of their pixel's estimate, pixel_threshold.py) or off (each against its
own, before issue 13); default: the engine's. Each run also prints the floor's (the bottom quarter's) mean
luminance beside the reference's.

Errors on luminance (Rec. 709) against the reference: the mean relative
error over the pixels brighter than 1% of the reference's mean (the
tests' measure) and the relative RMSE; "corr." removes the reference's own
noise in quadrature (e^2 - e_ref^2). Cycles' time to reach Lightcuts'
error: from the sweep's measured error-vs-time slope (a least-squares
line of log error against log time over the sweep points, corrected
errors), extrapolated (or interpolated) to Lightcuts' corrected error;
the 1/sqrt(spp) law from the nearest point beside it; both in wall and in
CPU seconds (on a shared machine the CPU figures are the steadier). The
script says which sweep points the slope comes from.

CPU seconds are every process's (cpu_since): this one's, all its threads
(Cycles renders in threads of this process), plus each worker process's
from /proc/PID/stat (Lightcuts' tiles run in worker processes; their
start-up and set-up included); Lightcuts' line also prints the workers' own
count (their replies' process_time, worker_cpu_seconds) beside it, and
every render the 1-minute load average at its start and end.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib
import json
import math
import os
import resource
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
# not tools/bench itself (python puts a script's folder first): its cycles.py
# would shadow Blender's Cycles add-on, and scene.cycles would not exist
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from tools.bench.cycles_reference import read_rgb, write_rgb  # noqa: E402

BLEND = os.path.join(ROOT, "blend_scenes", "interior.blend")
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def errors(img, ref):
    """(mean relative luminance error over pixels > 1% of the mean, relative RMSE)."""
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    mask = yr > 0.01 * yr.mean()
    mean_rel = float(np.mean(np.abs(y[mask] - yr[mask]) / yr[mask]))
    rmse = float(np.sqrt(np.mean((y - yr) ** 2)) / yr.mean())
    return mean_rel, rmse


def _process_cpu(stat_text):
    """utime + stime seconds of one /proc/PID/stat line (fields 14 and 15; the
    name in parentheses may hold spaces)."""
    fields = stat_text[stat_text.rindex(")") + 2:].split()   # fields[0] is field 3 (state)
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_snapshot():
    """The CPU seconds of every process this one runs on: its own (all its
    threads: Cycles' render threads, Embree's, numpy's), each live descendant's
    (/proc/PID/stat: the Lightcuts worker processes, wherever their CPU went,
    start-up and set-up included) and its reaped children's (getrusage).
    (own, {pid: seconds}, reaped); linux (without /proc: own and reaped only)."""
    children, cpu = {}, {}
    try:
        names = [d for d in os.listdir("/proc") if d.isdigit()]
    except OSError:
        names = []
    for d in names:
        try:
            with open(f"/proc/{d}/stat") as fh:
                text = fh.read()
        except OSError:
            continue            # (a process that ended meanwhile)
        ppid = int(text[text.rindex(")") + 2:].split()[1])
        children.setdefault(ppid, []).append(int(d))
        cpu[int(d)] = _process_cpu(text)
    mine, todo = {}, list(children.get(os.getpid(), []))
    while todo:
        pid = todo.pop()
        mine[pid] = cpu[pid]
        todo.extend(children.get(pid, []))
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time(), mine, ru.ru_utime + ru.ru_stime


def cpu_since(before):
    """CPU seconds of every process (this one, its descendants, its reaped
    children) since cpu_snapshot() ``before``: (all, own, descendants')."""
    own0, kids0, reaped0 = before
    own1, kids1, reaped1 = cpu_snapshot()
    kids = sum(t - kids0.get(pid, 0.0) for pid, t in kids1.items())
    # a child reaped meanwhile: its whole life is in getrusage; its part before is not this render's
    gone = sum(t for pid, t in kids0.items() if pid not in kids1)
    kids += max(reaped1 - reaped0 - gone, 0.0)
    return own1 - own0 + kids, own1 - own0, kids


def load_average():
    """The 1-minute load average ("-" where the system has none)."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "-"


def corrected(e, e_ref):
    return math.sqrt(max(e * e - e_ref * e_ref, 0.0))


# Filter Glossy (scene.cycles.blur_glossy) of both renderers (--blur-glossy;
# 0: off, the matched tests'), and Lightcuts' own when it differs
# (--lightcuts-blur-glossy: the setting ignored)
BLUR_GLOSSY = {"cycles": 0.0, "lightcuts": 0.0}


def load(width, height, renderer="lightcuts"):
    import specular_scenes
    bpy.ops.wm.open_mainfile(filepath=BLEND)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.use_border = False
    scene.cycles.diffuse_bounces = 0
    scene.cycles.volume_bounces = 0
    scene.cycles.blur_glossy = BLUR_GLOSSY[renderer]   # (Filter Glossy)
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    return scene, specular_scenes


def render_cycles(width, height, samples, seed, threads, path):
    """(RGB, wall seconds, CPU seconds, load averages at start and end) of one
    Cycles render (CPU: every process's, cpu_since; Cycles renders in
    threads of this one)."""
    scene, specular_scenes = load(width, height, "cycles")
    specular_scenes.cycles_settings_specular(scene, samples, seed, threads)
    scene.cycles.blur_glossy = BLUR_GLOSSY["cycles"]   # (cycles_settings_specular sets 0)
    scene.render.filepath = path
    load0 = load_average()
    t0, c0 = time.perf_counter(), cpu_snapshot()
    bpy.ops.render.render(write_still=True)
    wall, (cpu, _, _) = time.perf_counter() - t0, cpu_since(c0)
    return read_rgb(path), wall, cpu, (load0, load_average())


def render_lightcuts(width, height, path, glossy_samples=None, pixel_threshold=None):
    """(RGB, wall seconds, CPU seconds of every process (cpu_since: this one's
    threads and the worker processes', from /proc), stats) through the engine
    at its defaults (glossy_samples: its Glossy Samples instead;
    pixel_threshold: RenderSettings.pixel_threshold). stats gains
    cpu_own / cpu_descendants (cpu_since's split), cpu_reported (this
    process plus the workers' own replies, worker_cpu_seconds) and
    load_start / load_end."""
    scene, _ = load(width, height)
    scene.render.engine = "LIGHTCUTS"
    if glossy_samples is not None:
        scene.lightcuts.glossy_samples = glossy_samples
    scene.render.filepath = path
    engine = importlib.import_module("lightcuts_addon.engine")
    engine.LAST_RENDER = {}
    make_settings = engine.make_settings
    if pixel_threshold is not None:   # (a core setting the add-on does not show)
        engine.make_settings = lambda props: dataclasses.replace(make_settings(props),
                                                                 pixel_threshold=pixel_threshold)
    load0 = load_average()
    t0, c0 = time.perf_counter(), cpu_snapshot()
    try:
        bpy.ops.render.render(write_still=True)
    finally:
        engine.make_settings = make_settings
    wall, (cpu, cpu_own, cpu_kids) = time.perf_counter() - t0, cpu_since(c0)
    record = engine.LAST_RENDER
    if record.get("error") or not record.get("stats"):
        raise SystemExit(f"Lightcuts render failed: {record.get('error') or 'the engine did not run'}")
    stats = record["stats"].as_dict()   # (a flat dict; the engine's own times beside the phases)
    stats.update({f"time_{k}": v for k, v in dataclasses.asdict(record["times"]).items()})
    stats.update(cpu_own=cpu_own, cpu_descendants=cpu_kids,
                 cpu_reported=cpu_own + float(stats.get("worker_cpu_seconds", 0.0)),
                 load_start=load0, load_end=load_average())
    return read_rgb(path), wall, cpu, stats


def reference(width, height, samples, threads, cache):
    """(image, its own mean relative error, its relative RMSE noise, seconds, cached)."""
    with open(BLEND, "rb") as fh:       # the file's content, not its time (a checkout rewrites it)
        content = hashlib.sha1(fh.read()).hexdigest()
    key = json.dumps([content, width, height, samples, bpy.app.version_string]
                     + ([BLUR_GLOSSY["cycles"]] if BLUR_GLOSSY["cycles"] else []))
    path = os.path.join(cache, f"interior_ref_{width}x{height}_{samples}_"
                               f"{hashlib.sha1(key.encode()).hexdigest()[:10]}.exr")
    meta = path[:-4] + ".json"
    if os.path.exists(path) and os.path.exists(meta):
        with open(meta) as fh:
            m = json.load(fh)
        return read_rgb(path), m["noise_mean_rel"], m["noise_rmse"], m["seconds"], True
    os.makedirs(cache, exist_ok=True)
    halves, seconds = [], 0.0
    for seed in (1, 2):
        img, wall, _, _ = render_cycles(width, height, samples // 2, seed, threads, path + f".seed{seed}.exr")
        halves.append(img)
        seconds += wall
        print(f"  reference half, seed {seed}: {samples // 2} spp, {wall:.1f} s", flush=True)
    ref = 0.5 * (halves[0] + halves[1])
    y, yr = (halves[0] - halves[1]) @ LUMINANCE, ref @ LUMINANCE
    mask = yr > 0.01 * yr.mean()
    noise_mean = float(np.mean(np.abs(y[mask]) / 2 / yr[mask]))
    noise_rmse = float(np.sqrt(np.mean((y / 2) ** 2)) / yr.mean())
    tmp = path + ".tmp.exr"
    write_rgb(tmp, ref, {"lightcuts:samples": samples})
    os.replace(tmp, path)
    with open(meta + ".tmp", "w") as fh:
        json.dump({"noise_mean_rel": noise_mean, "noise_rmse": noise_rmse, "seconds": seconds}, fh)
    os.replace(meta + ".tmp", meta)
    for seed in (1, 2):
        os.remove(path + f".seed{seed}.exr")
    return ref, noise_mean, noise_rmse, seconds, False


def time_to_error(rows, target):
    """Cycles' seconds to reach the corrected mean error ``target`` from the
    sweep rows (spp, seconds, corrected mean error): the least-squares line
    of log error against log seconds (its slope printed), and the 1/sqrt(spp)
    law from the nearest point. (slope, seconds by slope, n_eq by law, seconds by law)."""
    pts = [(r[1], r[2]) for r in rows if r[2] > 0]
    if not pts or target <= 0:
        return None
    lt, le = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    if len(pts) >= 2:
        slope, icpt = np.polyfit(lt, le, 1)
        t_slope = float(math.exp((math.log(target) - icpt) / slope))
    else:
        slope, t_slope = float("nan"), float("nan")
    n, t, e = min(rows, key=lambda r: abs(math.log(max(r[2], 1e-12) / target)))
    n_eq = n * (e / target) ** 2
    return float(slope), t_slope, n_eq, t * n_eq / n


def run_size(width, height, args):
    print(f"\n== interior {width}x{height}", flush=True)
    ref, e_ref, r_ref, ref_seconds, cached = reference(width, height, args.ref_samples, args.threads, args.cache)
    print(f"Cycles reference {args.ref_samples} spp (two seeds){' (cached)' if cached else ''}: "
          f"{ref_seconds:.1f} s, its own mean relative error {100 * e_ref:.2f}%, relative RMSE "
          f"{100 * r_ref:.2f}%", flush=True)
    out = os.path.join(args.cache, f"interior_{width}x{height}")
    for glossy in args.glossy_samples:
        for mode in args.pixel_threshold:
            img, wall, cpu, lc_mean_c = run_lightcuts(width, height, out, glossy, ref, e_ref, r_ref, mode)
    run_sweep(width, height, args, out, ref, e_ref, r_ref, wall, cpu, lc_mean_c)


def run_lightcuts(width, height, out, glossy, ref, e_ref, r_ref, pixel_threshold=None):
    """Lightcuts at its defaults (Glossy Samples ``glossy``, None: the
    engine's; pixel_threshold None: the engine's); prints its figures;
    (image, wall, CPU, corrected mean error)."""
    img, wall, cpu, stats = render_lightcuts(width, height, out + "_lightcuts.exr", glossy, pixel_threshold)
    lc_mean, lc_rmse = errors(img, ref)
    lc_mean_c, lc_rmse_c = corrected(lc_mean, e_ref), corrected(lc_rmse, r_ref)
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    label = "defaults" if glossy is None else f"Glossy Samples {glossy}"
    if pixel_threshold is not None:
        label += f", pixel threshold {'on' if pixel_threshold else 'off'}"
    print(f"Lightcuts ({label}): {wall:.1f} s wall, {cpu:.1f} s CPU of all processes (this one "
          f"{stats['cpu_own']:.1f}, its workers {stats['cpu_descendants']:.1f}; the workers' own count "
          f"gives {stats['cpu_reported']:.1f}), load {stats['load_start']} -> {stats['load_end']}; "
          f"{stats['lights']} lights, cut mean "
          f"{stats['cut_mean']:.1f}, secondary points {stats.get('secondary_points')}; mean relative error "
          f"{100 * lc_mean:.2f}% (corr. {100 * lc_mean_c:.2f}%), relative RMSE {100 * lc_rmse:.2f}% "
          f"(corr. {100 * lc_rmse_c:.2f}%), luminance ratio {y.mean() / yr.mean():.4f}; phases: "
          + ", ".join(f"{k[5:]} {v:.2f}" for k, v in stats.items()
                      if k.startswith("time_") and isinstance(v, float) and v >= 0.05), flush=True)
    # the floor: the bottom quarter of the image (its glossy lobe's bounce, issue 13)
    q = img.shape[0] - img.shape[0] // 4
    print(f"Floor (bottom quarter) mean luminance: Lightcuts {y[q:].mean():.4f}, Cycles reference "
          f"{yr[q:].mean():.4f} (ratio {y[q:].mean() / yr[q:].mean():.4f})", flush=True)
    return img, wall, cpu, lc_mean_c


def run_sweep(width, height, args, out, ref, e_ref, r_ref, wall, cpu, lc_mean_c):
    """Cycles at each sweep count and its time to Lightcuts' error (the last run's)."""
    rows = []
    for n in args.sweep:
        cimg, cwall, ccpu, (l0, l1) = render_cycles(width, height, n, 7, args.threads,
                                                    out + f"_cycles_{n}.exr")
        m, r = errors(cimg, ref)
        rows.append((n, cwall, corrected(m, e_ref), ccpu))
        print(f"Cycles {n} spp: {cwall:.1f} s wall, {ccpu:.1f} s CPU, load {l0} -> {l1}; mean relative "
              f"error {100 * m:.2f}% "
              f"(corr. {100 * corrected(m, e_ref):.2f}%), relative RMSE {100 * r:.2f}% "
              f"(corr. {100 * corrected(r, r_ref):.2f}%)", flush=True)
    for label, col, own in (("wall", 1, wall), ("CPU", 3, cpu)):
        est = time_to_error([(r[0], r[col], r[2]) for r in rows], lc_mean_c)
        if est is None:
            continue
        slope, t_slope, n_eq, t_law = est
        print(f"Cycles to Lightcuts' mean error {100 * lc_mean_c:.2f}% (corr.), {label} seconds: measured "
              f"slope {slope:.3f} (log error / log time over {', '.join(str(r[0]) for r in rows)} spp) -> "
              f"~{t_slope:.0f} s = x{t_slope / own:.2f} Lightcuts' {label} time; 1/sqrt(spp) from the "
              f"nearest point -> ~{n_eq:.0f} spp, ~{t_law:.0f} s = x{t_law / own:.2f}", flush=True)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="320x240,640x480")
    ap.add_argument("--ref-samples", type=int, default=1024)
    ap.add_argument("--sweep", default="16,64,256")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cache", default=os.path.join("/tmp", "lightcuts_bench_interior"))
    ap.add_argument("--pixel-threshold", default="", help="on,off: Lightcuts once per value (default: the engine's)")
    ap.add_argument("--glossy-samples", default="", help="Lightcuts' Glossy Samples, one run per value "
                                                         "(comma-separated; default: the engine's)")
    ap.add_argument("--blur-glossy", type=float, default=0.0,
                    help="Filter Glossy of both renderers (default 0: off, as the matched tests)")
    ap.add_argument("--lightcuts-blur-glossy", type=float, default=None,
                    help="Lightcuts' Filter Glossy when it differs from --blur-glossy (the setting ignored)")
    args = ap.parse_args(argv)
    BLUR_GLOSSY["cycles"] = args.blur_glossy
    BLUR_GLOSSY["lightcuts"] = args.blur_glossy if args.lightcuts_blur_glossy is None else args.lightcuts_blur_glossy
    args.glossy_samples = [int(s) for s in args.glossy_samples.split(",") if s] or [None]
    args.pixel_threshold = [m.strip() == "on" for m in args.pixel_threshold.split(",") if m.strip()] or [None]
    args.sweep = [int(s) for s in args.sweep.split(",") if s]
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.split("x"))
        run_size(w, h, args)


if __name__ == "__main__":
    main()
