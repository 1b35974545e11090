"""Benchmark: Lightcuts against the exact reference in a many-light room.

    python -m tools.bench.core [--sizes 1000 4000 16000 64000]
                                   [--width 640 --height 480]
                                   [--ref-pixels 4096] [--error 0.02] [--repeat 1]
                                   [--threads T] [--no-block-cuts] [--no-processes]

For each light count N it renders the deterministic room of
``testscenes.room_with_point_lights`` with Lightcuts (whole image), then the
exact reference (every light, every shadow ray) in the same run. The reference
of a whole 640x480 image at N = 64,000 would trace 2e10 shadow rays, so it is
rendered on a fixed, seeded subset of pixels and its time scaled by
(pixels / subset); the script says so on every line where it does. Error
percentiles compare Lightcuts and the reference on the same pixels.

Lightcuts renders with the defaults of RenderSettings (coherent block cuts,
De Bodt & Dutre 2008, sec. 3.2) unless --no-block-cuts asks for a cut per pixel; the
visibility grid is off (the reference has none).

Targets (core issue): N = 4,000: average cut <= 160 and speedup >= 10x;
N = 64,000: average cut <= 400 and speedup >= 50x; Lightcuts' time <= 3x the
time Embree spends on its rays. Two measures of the last:
- work / Embree: the tile workers' phase times (cut selection + shading +
  shadow rays) against the shadow-ray phase, each summed over threads. With
  more than one thread, a phase also holds the waits for Python's lock.
- CPU / Embree CPU: the CPU time over the whole render (camera rays,
  tiles, everything, all threads: time.process_time of this process, plus
  every second the worker processes report, their start-up and BVH builds
  included: stats.worker_cpu_seconds) against the CPU time inside
  Embree's calls (camera and shadow rays, in this process and the workers:
  Tracer.cpu_seconds). Waits count on neither side, and the whole render
  counts, so this is the stricter one; it is the one checked.
The per-phase times say where the rest goes. Tiles render in worker
processes (RenderSettings.processes, workers.py) unless --no-processes asks
for threads, or --threads 1 for this process alone.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from lightcuts_core import testscenes
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.shading import LUMINANCE64



def pixel_subset(width: int, height: int, count: int, seed: int = 1) -> np.ndarray:
    """(count, 2) distinct (x, y) pixels chosen with a seeded generator."""
    count = min(count, width * height)
    flat = np.sort(np.random.default_rng(seed).choice(width * height, size=count, replace=False))
    return np.stack([flat % width, flat // width], axis=1)


def run(sizes, width, height, ref_pixels, error, max_cut, threads, block_cuts=None, out=sys.stdout,
        repeat=1, processes=None):
    if block_cuts is None:
        block_cuts = RenderSettings().block_cuts
    if processes is None:
        processes = RenderSettings().processes
    b = RenderSettings().block_size
    mode = f"coherent block cuts ({b}x{b})" if block_cuts else "plain (a cut per pixel)"
    print(f"# Lightcuts benchmark: room_with_point_lights at {width}x{height}, error {error}, "
          f"max_cut {max_cut}, threads {threads or 'all'} ({'processes' if processes else 'threads'}), "
          f"{mode}", file=out)
    print("# times in seconds; phase times summed over worker threads; 'ref' is the exact "
          "reference", file=out)
    rows = []
    for n in sizes:
        scene = testscenes.room_with_point_lights(n, width, height)
        renderer = Renderer(scene, threads=threads)
        n_pixels = width * height
        subset = None if ref_pixels >= n_pixels else pixel_subset(width, height, ref_pixels)
        # Lightcuts and the reference in turn, `repeat` times: on a shared
        # machine the load changes between runs, so the speed-up of each
        # pair is reported and the medians are compared.
        t_lcs, t_refs, works, embrees, cpus, embree_cpus = [], [], [], [], [], []
        for _ in range(max(repeat, 1)):
            t0, c0, e0 = time.perf_counter(), time.process_time(), renderer.tracer.cpu_seconds
            lc = renderer.render(RenderSettings(error=error, max_cut=max_cut, threads=threads,
                                                block_cuts=block_cuts, visibility_grid=False,
                                                processes=processes))
            t_lcs.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0 + lc.stats.worker_cpu_seconds)
            embree_cpus.append(renderer.tracer.cpu_seconds - e0)
            s = lc.stats
            works.append(s.times.cut_selection + s.times.shading + s.times.shadow_rays)
            embrees.append(s.times.shadow_rays)
            t0 = time.perf_counter()
            ref = renderer.render(RenderSettings(reference=True, threads=threads, processes=processes),
                                  pixels=subset)
            t_refs.append(time.perf_counter() - t0)
        t_lc, t_ref_run = float(np.median(t_lcs)), float(np.median(t_refs))
        if subset is None:
            xs, ys = np.divmod(np.arange(n_pixels), width)[::-1]
            t_ref, scaled = t_ref_run, ""
        else:
            xs, ys = subset[:, 0], subset[:, 1]
            t_ref = t_ref_run * n_pixels / len(subset)
            scaled = f" (reference on {len(subset)} pixels, time scaled x{n_pixels / len(subset):.1f})"
        lum_lc = lc.radiance[ys, xs] @ LUMINANCE64
        lum_ref = ref.radiance[ys, xs] @ LUMINANCE64
        lit = lum_ref > 1e-3 * np.median(lum_ref[lum_ref > 0])
        rel = np.abs(lum_lc - lum_ref)[lit] / lum_ref[lit]
        work, embree = float(np.median(works)), float(np.median(embrees))
        cpu_ratios = [c / max(e, 1e-9) for c, e in zip(cpus, embree_cpus)]
        scale = t_ref / t_ref_run
        pair_speedups = [tr * scale / tl for tl, tr in zip(t_lcs, t_refs)]
        row = dict(n=n, cut_mean=s.cut_mean, cut_max=s.cut_max, rays=s.shadow_rays_per_pixel,
                   t_lc=t_lc, t_ref=t_ref, speedup=t_ref / t_lc, mean=100 * rel.mean(),
                   p99=100 * np.percentile(rel, 99), p999=100 * np.percentile(rel, 99.9),
                   embree=embree, work=work, stats=s, cpu=float(np.median(cpus)),
                   embree_cpu=float(np.median(embree_cpus)), cpu_ratio=float(np.median(cpu_ratios)),
                   pair_speedups=pair_speedups, works=works, embrees=embrees)
        rows.append(row)
        print(f"N={n:6d} | cut mean {row['cut_mean']:6.1f} max {row['cut_max']:4d} | "
              f"{row['rays']:6.1f} shadow rays/px | lightcuts {t_lc:7.1f} s | ref {t_ref:8.1f} s | "
              f"speedup {row['speedup']:6.1f}x | rel. error mean {row['mean']:.2f}% p99 {row['p99']:.2f}% "
              f"p99.9 {row['p999']:.2f}%{scaled}", file=out, flush=True)
        print(f"         phases: tree {s.times.tree_build:.2f} s, bvh {s.times.bvh_build:.2f} s, "
              f"camera rays {s.times.camera_rays:.2f} s, cut selection {s.times.cut_selection:.1f} s, "
              f"shading {s.times.shading:.1f} s, shadow rays (embree) {s.times.shadow_rays:.1f} s | "
              f"lightcuts work / embree time = {work / max(row['embree'], 1e-9):.2f}x",
              file=out, flush=True)
        print(f"         CPU: lightcuts {row['cpu']:.1f} s (whole render, {s.workers}), in Embree "
              f"{row['embree_cpu']:.1f} s (camera + shadow rays): CPU / Embree CPU = {row['cpu_ratio']:.2f}x",
              file=out, flush=True)
        if len(t_lcs) > 1:
            print(f"         {len(t_lcs)} alternating runs (medians above): lightcuts "
                  + ", ".join(f"{t:.1f}" for t in t_lcs) + " s; ref "
                  + ", ".join(f"{t * scale:.1f}" for t in t_refs) + " s; speedup per pair "
                  + ", ".join(f"{x:.1f}x" for x in pair_speedups) + "; work / embree "
                  + ", ".join(f"{w / max(e, 1e-9):.2f}x" for w, e in zip(works, embrees))
                  + "; CPU / Embree CPU " + ", ".join(f"{x:.2f}x" for x in cpu_ratios),
                  file=out, flush=True)
        renderer.close()
    by_n = {r["n"]: r for r in rows}
    checks = []
    if 4000 in by_n:
        r = by_n[4000]
        checks.append(("N=4000 average cut <= 160", r["cut_mean"] <= 160, f"{r['cut_mean']:.1f}"))
        checks.append(("N=4000 speedup >= 10x", r["speedup"] >= 10, f"{r['speedup']:.1f}x"))
    if 64000 in by_n:
        r = by_n[64000]
        checks.append(("N=64000 average cut <= 400", r["cut_mean"] <= 400, f"{r['cut_mean']:.1f}"))
        checks.append(("N=64000 speedup >= 50x", r["speedup"] >= 50, f"{r['speedup']:.1f}x"))
    for r in rows:
        checks.append((f"N={r['n']} lightcuts CPU <= 3x Embree CPU", r["cpu_ratio"] <= 3,
                       f"{r['cpu_ratio']:.2f}x; phases: work / embree {r['work'] / max(r['embree'], 1e-9):.2f}x"))
    for label, ok, value in checks:
        print(f"target {label}: {'met' if ok else 'NOT met'} ({value})", file=out)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.core", description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000, 64000])
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--ref-pixels", type=int, default=4096,
                        help="pixels of the exact reference (all pixels if >= width*height)")
    parser.add_argument("--error", type=float, default=0.02)
    parser.add_argument("--max-cut", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--repeat", type=int, default=1,
                        help="run Lightcuts and the reference in turn this many times (medians)")
    parser.add_argument("--block-cuts", action=argparse.BooleanOptionalAction, default=None,
                        help="coherent block cuts (De Bodt & Dutre 2008, sec. 3.2; the default, as in RenderSettings); "
                             "--no-block-cuts: a cut per pixel")
    parser.add_argument("--processes", action=argparse.BooleanOptionalAction, default=None,
                        help="tiles in worker processes (the default, as in RenderSettings); "
                             "--no-processes: in threads of this process")
    args = parser.parse_args(argv)
    run(args.sizes, args.width, args.height, args.ref_pixels, args.error, args.max_cut, args.threads,
        block_cuts=args.block_cuts, repeat=args.repeat, processes=args.processes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
