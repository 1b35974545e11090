"""Cost of light sets (lightcuts_core/lightsets.py): the furnished room
with its point lights split into S sets (one tree per set: more roots,
clusters that may no longer merge across sets), with and without rules.

    .venv/bin/python tools/bench/bench_lightsets.py [--lights 4000] [--sets 4]
        [--width 160] [--height 120] [--threads N]

Prints per configuration: seconds, mean cut size, shadow rays per pixel
and mean relative luminance error against the exact reference of the same
configuration (error 0.02, block cuts, no visibility grid):

- plain: no light sets;
- split: the lights in S sets, no rules (the cost of the split alone);
- linked: set 0 lights only objects a and b (light linking: the points
  of c and d, half of the surfaces, refine no node of set 0);
- groups: S light groups (the per-group passes);
- no-shadow: set 0 without shadows, set 1 blocked by half of the objects.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from lightcuts_core import lightsets, testscenes
from lightcuts_core.render import Renderer, RenderSettings

LUM = np.array([0.2126, 0.7152, 0.0722])


def configurations(scene, n_sets):
    t = scene.n_triangles
    obj = (np.arange(t) % 4).astype(np.int32)   # 4 objects: the triangles in turn (each seen everywhere)
    base = dict(tri_object=obj, object_names=("a", "b", "c", "d"), object_pass_index=np.arange(4, dtype=np.int32))
    sets = (np.arange(scene.n_omni) % n_sets).astype(np.int32)
    flags = np.full(n_sets, lightsets.SET_SHADOW, np.int32)
    receivers = np.ones((n_sets, 4), bool)
    receivers[0, 2:] = False
    blockers = np.ones((n_sets, 4), bool)
    blockers[min(1, n_sets - 1), 2:] = False
    no_shadow = flags.copy()
    no_shadow[0] = 0
    yield "plain", dict(base)
    yield "split", dict(base, light_set_omni=sets, light_set_flags=flags)
    yield "linked", dict(base, light_set_omni=sets, light_set_flags=flags, light_set_receivers=receivers)
    yield "groups", dict(base, light_set_omni=sets, light_set_flags=flags,
                         light_set_group=np.arange(n_sets, dtype=np.int32),
                         light_group_names=tuple(f"g{i}" for i in range(n_sets)))
    yield "no-shadow", dict(base, light_set_omni=sets, light_set_flags=no_shadow, light_set_blockers=blockers)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lights", type=int, default=4000)
    ap.add_argument("--sets", type=int, default=4)
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args(argv)
    scene = testscenes.room_with_point_lights(args.lights, args.width, args.height)
    print(f"room {args.width}x{args.height}, {scene.n_lights} point lights, {args.sets} sets")
    settings = RenderSettings(block_cuts=True, visibility_grid=False, threads=args.threads, processes=False)
    for label, fields in configurations(scene, args.sets):
        sc = dataclasses.replace(scene, **fields).validate()
        renderer = Renderer(sc, threads=args.threads)
        renderer.render(dataclasses.replace(settings, error=0.5))   # warm: forest, subset tracers
        t0 = time.perf_counter()
        result = renderer.render(settings)
        seconds = time.perf_counter() - t0
        reference = renderer.render(RenderSettings(reference=True, threads=args.threads, processes=False))
        renderer.close()
        y, r = result.radiance @ LUM, reference.radiance @ LUM
        lit = r > 1e-3 * r.max()
        err = float(np.mean(np.abs(y[lit] - r[lit]) / r[lit]))
        s = result.stats
        print(f"{label:10s}: {seconds:6.2f} s, cut {s.cut_mean:6.1f}, "
              f"{s.shadow_rays_per_pixel:6.1f} shadow rays/px, mean error {100 * err:.2f}%", flush=True)


if __name__ == "__main__":
    main()
