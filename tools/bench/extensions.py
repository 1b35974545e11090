"""Benchmark of the extensions of De Bodt & Dutre 2008 against plain Lightcuts, in one run.

    python -m tools.bench.extensions [--width 320 --height 240]
                                              [--ref-pixels 3000] [--scenes conference partitions]
                                              [--repeat N] [--modes plain "visibility grid" ...]
                                              [--indirect] [--block KEY=VALUE ...]

For the conference room (4,000 lights on its 24 fixtures) and a shadow-heavy
room (2,000 lights, most behind partitions) it renders with plain Lightcuts,
each extension alone and all combined, and prints the average cut, the
render time, the preprocess time (the visibility grid, built once per scene
and cached on disk: the first build is timed, later renders reuse it), the
error percentiles against the exact reference on a fixed pixel subset and
how many of its pixels are off by more than 10% (e.g. black pixels from a
wrong mark of the sampled visibility grid).
Other scenes: room (4,000 point lights), area (4,000 lights on area
panels, oriented), cornell (Cornell box). --indirect adds VPLs (indirect
light) to every mode. --block overrides block-cut settings of the modes
with block cuts, e.g. --block block_size=4 block_coherence=0.8.
Times are wall seconds and CPU seconds (all threads, and the worker
processes' CPU for their tiles) of this run;
on a shared machine CPU time varies less. With --repeat N every mode is
rendered N times, alternating, and the medians are printed. Compare ratios
within one run.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time

import numpy as np

from lightcuts_core import testscenes
from tools.bench.core import pixel_subset
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.shading import LUMINANCE64

_OFF = dict(block_cuts=False, visibility_grid=False, lower_bounds=False)
MODES = {
    "plain": dict(_OFF),
    "visibility grid": dict(_OFF, visibility_grid=True),
    "lower bounds": dict(_OFF, lower_bounds=True),
    "block cuts": dict(_OFF, block_cuts=True),
    "grid + lower": dict(_OFF, visibility_grid=True, lower_bounds=True),
    "grid + block": dict(_OFF, block_cuts=True, visibility_grid=True),
}


def _scene(name, width, height):
    if name == "conference":
        from tools.bench.objscene import conference_scene
        return conference_scene(n_lights=4000, width=width, height=height)
    if name == "partitions":
        return testscenes.partition_room(2000, width, height)
    if name == "room":
        return testscenes.room_with_point_lights(4000, width, height)
    if name == "area":
        return testscenes.room_with_area_lights(4000, width, height)
    if name == "cornell":
        return testscenes.cornell_box(width=width, height=height)
    raise ValueError(f"unknown scene {name!r}")


def run(scenes, width, height, ref_pixels, error, out=sys.stdout, repeat=1, modes=None, indirect=False,
        block=None):
    cache_dir = tempfile.mkdtemp(prefix="lightcuts-bench-cache-")
    modes = list(MODES) if modes is None else modes
    print(f"# extensions benchmark at {width}x{height}, error {error}; reference on {ref_pixels} "
          f"pixels; visibility-grid cache in {cache_dir} (built fresh); each mode rendered "
          f"{repeat}x, alternating, medians of wall and process CPU seconds"
          f"{'; indirect light (VPLs)' if indirect else ''}{f'; block cuts {block}' if block else ''}", file=out)
    for name in scenes:
        scene = _scene(name, width, height)
        renderer = Renderer(scene)
        subset = pixel_subset(width, height, ref_pixels)
        xs, ys = subset[:, 0], subset[:, 1]
        ref = renderer.render(RenderSettings(reference=True, indirect=indirect), pixels=subset)
        lum_ref = ref.radiance[ys, xs] @ LUMINANCE64
        lit = lum_ref > 1e-3 * np.median(lum_ref[lum_ref > 0])
        pre = {}
        wall = {m: [] for m in modes}
        cpu = {m: [] for m in modes}
        last = {}
        for _ in range(repeat):
            for mode in modes:
                settings = dict(MODES[mode], indirect=indirect)
                if settings.get("block_cuts") and block:
                    settings.update(block)
                if settings.get("visibility_grid") and renderer.visibility is None:
                    t0 = time.perf_counter()
                    renderer.visibility_grid(cache_dir)
                    pre[mode] = time.perf_counter() - t0
                t0, c0 = time.perf_counter(), time.process_time()
                last[mode] = renderer.render(RenderSettings(error=error, visibility_cache_dir=cache_dir,
                                                            **settings))
                wall[mode].append(time.perf_counter() - t0)
                # (this process and the worker processes)
                cpu[mode].append(time.process_time() - c0 + last[mode].stats.worker_cpu_seconds)
        base = None
        for mode in modes:
            res = last[mode]
            lum = res.radiance[ys, xs] @ LUMINANCE64
            rel = np.abs(lum - lum_ref)[lit] / lum_ref[lit]
            cut, t, c = res.stats.cut_mean, float(np.median(wall[mode])), float(np.median(cpu[mode]))
            if base is None:
                base = (cut, t, c)
            print(f"{name:11s} {mode:16s} | cut {cut:6.1f} ({100 * (cut / base[0] - 1):+5.0f}%) | "
                  f"render {t:6.1f} s ({100 * (t / base[1] - 1):+5.0f}%) | "
                  f"cpu {c:6.1f} s ({100 * (c / base[2] - 1):+5.0f}%) | preprocess {pre.get(mode, 0.0):5.1f} s | "
                  f"error mean {100 * rel.mean():.2f}% p99 {100 * np.percentile(rel, 99):.2f}% "
                  f"max {100 * rel.max():.2f}% | >10%: {int((rel > 0.1).sum())} of {rel.size} px",
                  file=out, flush=True)
        renderer.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.extensions",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", nargs="+", default=["conference", "partitions"])
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--ref-pixels", type=int, default=3000)
    parser.add_argument("--error", type=float, default=0.02)
    parser.add_argument("--repeat", type=int, default=1,
                        help="render every mode this many times, alternating (medians are printed)")
    parser.add_argument("--modes", nargs="+", default=None, choices=list(MODES),
                        help="the modes to run (default: all; the first is the baseline)")
    parser.add_argument("--indirect", action="store_true", help="indirect light (VPLs) in every mode")
    parser.add_argument("--block", nargs="+", default=[], metavar="KEY=VALUE",
                        help="block-cut settings for the block modes (block_size, block_split_cut, "
                             "block_coherence)")
    args = parser.parse_args(argv)
    block = {}
    for item in args.block:
        key, _, value = item.partition("=")
        if key not in ("block_size", "block_split_cut", "block_coherence"):
            parser.error(f"--block: unknown setting {key!r}")
        block[key] = float(value) if key == "block_coherence" else int(value)
    run(args.scenes, args.width, args.height, args.ref_pixels, args.error, repeat=args.repeat,
        modes=args.modes, indirect=args.indirect, block=block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
