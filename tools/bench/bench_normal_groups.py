"""The grouping by normal of block cuts on scenes without normal maps
(issue 13: a change for normal maps must not slow plain scenes): the
conference room (tools/bench/objscene.conference_scene) and the
benchmark room (testscenes.room_with_point_lights, its plain materials),
rendered with block cuts with blockcuts.NORMAL_GROUP_QUARTERS "mapped"
(tried in session 15, off by default: a block with a normal- or bump-mapped point whose
normals spread wider than NORMAL_GROUP_DEG starts as its four quarters
grouped by normal; these scenes have none), "all" (every such block, mapped
or not) and None (session 11's windows of four blocks cut in four blocks
everywhere, the default), interleaved, their order reversed every other round. In this process (threads, no worker processes: the module
switch reaches every render), visibility grid off.

    .venv/bin/python tools/bench/bench_normal_groups.py [--size 320x240] [--lights 4000] [--repeat 3]

Prints per scene and grouping: process CPU best of --repeat and median,
cut mean, shadow rays per pixel (exact, the same every run), and each
mode's CPU against None's of the same round (median, range).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.abspath(os.path.join(HERE, "..", "..")))

from lightcuts_core import blockcuts, testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402
from tools.bench.objscene import conference_scene  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--lights", type=int, default=4000, help="the conference's lights")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    scenes = {"conference": conference_scene(n_lights=args.lights, width=w, height=h),
              "room (plain)": testscenes.room_with_point_lights(1000, w, h)}
    settings = RenderSettings(visibility_grid=False, processes=False)
    modes = ("mapped", "all", None)
    runs = [(name, mode) for name in scenes for mode in modes]
    renderers = {name: Renderer(sc) for name, sc in scenes.items()}
    cpu = {run: [] for run in runs}
    stats = {}
    try:
        for round_ in range(args.repeat):
            for run in (runs if round_ % 2 == 0 else runs[::-1]):
                blockcuts.NORMAL_GROUP_QUARTERS = run[1]
                try:
                    c0 = time.process_time()
                    res = renderers[run[0]].render(settings)
                    cpu[run].append(time.process_time() - c0)
                finally:
                    blockcuts.NORMAL_GROUP_QUARTERS = None
                stats[run] = res.stats
    finally:
        for r in renderers.values():
            r.close()
    for name in scenes:
        for mode in modes:
            c, s = cpu[(name, mode)], stats[(name, mode)]
            print(f"{name} {w}x{h}, NORMAL_GROUP_QUARTERS {mode}: CPU best {min(c):.2f} s, median "
                  f"{statistics.median(c):.2f} s; cut mean {s.cut_mean:.1f}, shadow rays/px "
                  f"{s.shadow_rays_per_pixel:.1f}; every run " + ", ".join(f"{v:.2f}" for v in c))
        for mode in modes[:-1]:
            ratio = [a / b - 1 for a, b in zip(cpu[(name, mode)], cpu[(name, None)])]
            print(f"{name}: {mode} against None, same round, median (range) of {args.repeat}: "
                  f"{100 * statistics.median(ratio):+.1f}% ({100 * min(ratio):+.1f}% to {100 * max(ratio):+.1f}%)",
                  flush=True)

if __name__ == "__main__":
    main()
