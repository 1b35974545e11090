"""Where the textured room's extra time goes: bench_textures' room
rendered as "plain nodes" and as "textured" (or another of its variants)
under cProfile, the tiles refined in this thread (one thread, no worker
processes), each render --repeat times interleaved; prints the phases
(RenderStats' PhaseTimes) and the functions whose own time (tottime,
best of the rounds) differs most between the two, and their sum by module.

    .venv/bin/python tools/bench/profile_textures.py [--glossy-samples 0] [--repeat 2] [--variant textured] [--top 25]

The profiler's clock is this thread's CPU time (time.thread_time: other
processes' load does not enter it). cProfile's own overhead (~1 us per
call) is in every figure, so the
function counts matter as much as the seconds: read the seconds as
shares, not as render times (bench_textures.py measures those).
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_textures import VARIANTS, textured  # noqa: E402

from lightcuts_core import testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402


def _serial(self, tiles, shade, tile_done, should_stop):
    """Renderer._run_in_threads in this thread (cProfile sees one thread)."""
    for i in tiles:
        tile_done(*shade(i))
        if should_stop():
            break


def profile_render(scene, settings):
    """(pstats.Stats, RenderResult) of one render in this thread."""
    renderer = Renderer(scene, threads=1)
    old = Renderer._run_in_threads
    Renderer._run_in_threads = _serial
    try:
        prof = cProfile.Profile(time.thread_time)  # (CPU of this thread: the machine is shared)
        prof.enable()
        result = renderer.render(settings)
        prof.disable()
    finally:
        Renderer._run_in_threads = old
        renderer.close()
    return pstats.Stats(prof), result


def own_times(stats):
    """{(file, line, function): (tottime s, calls)}."""
    return {key: (value[2], value[1]) for key, value in stats.stats.items()}


def _label(key):
    path, line, name = key
    return f"{os.path.basename(path)}:{line}({name})"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--lights", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--glossy-samples", type=int, default=None)
    ap.add_argument("--variant", default="textured", choices=[v for v in VARIANTS if VARIANTS[v]])
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args(argv)
    extra = {} if args.glossy_samples is None else {"glossy_samples": args.glossy_samples}
    settings = RenderSettings(visibility_grid=False, processes=False, threads=1, **extra)
    names = ["plain nodes", args.variant]
    scenes = {name: textured(testscenes.room_with_point_lights(args.lights, args.width, args.height),
                             *VARIANTS[name]) for name in names}
    best = {}
    for round_ in range(args.repeat):
        for name in (names if round_ % 2 == 0 else names[::-1]):
            stats, result = profile_render(scenes[name], settings)
            times = own_times(stats)
            total = sum(t for t, _ in times.values())
            if name not in best or total < best[name][0]:
                best[name] = (total, times, result)
    base_total, base, base_result = best[names[0]]
    total, times, result = best[names[1]]
    print(f"{args.width}x{args.height}, {args.lights} lights, glossy samples "
          f"{settings.glossy_samples}, best of {args.repeat} under cProfile (one thread): "
          f"{names[0]} {base_total:.2f} s, {names[1]} {total:.2f} s ({100 * (total / base_total - 1):+.1f}%); "
          f"shadow rays/px {base_result.stats.shadow_rays_per_pixel:.1f} / "
          f"{result.stats.shadow_rays_per_pixel:.1f}, cut {base_result.stats.cut_mean:.1f} / "
          f"{result.stats.cut_mean:.1f}")
    pb, pt = base_result.stats.times.as_dict(), result.stats.times.as_dict()
    print("phases (s): " + ", ".join(f"{k} {pb[k]:.2f} -> {pt[k]:.2f}" for k in pb if pb[k] + pt[k] > 0.005))
    keys = set(base) | set(times)
    diff = sorted(keys, key=lambda k: -(times.get(k, (0, 0))[0] - base.get(k, (0, 0))[0]))
    print(f"functions by own-time difference ({names[1]} - {names[0]}), s (calls):")
    for key in diff[:args.top]:
        t1, c1 = times.get(key, (0.0, 0))
        t0, c0 = base.get(key, (0.0, 0))
        print(f"  {t1 - t0:+.3f}  {t0:.3f} ({c0}) -> {t1:.3f} ({c1})  {_label(key)}")
    by_module = {}
    for key in keys:
        module = os.path.basename(key[0]) if key[0] != "~" else key[2].split(" ")[0]
        t0 = base.get(key, (0.0, 0))[0]
        t1 = times.get(key, (0.0, 0))[0]
        a, b = by_module.get(module, (0.0, 0.0))
        by_module[module] = (a + t0, b + t1)
    print("by module (own time, s): " + ", ".join(
        f"{m} {a:.2f} -> {b:.2f} ({b - a:+.2f})"
        for m, (a, b) in sorted(by_module.items(), key=lambda kv: -abs(kv[1][1] - kv[1][0]))[:14]))


if __name__ == "__main__":
    main()
