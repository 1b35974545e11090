"""Points inside a Soft Falloff sphere (docs/MATERIALS.md): the light
tree's bounds there and what the cuts cost, on the sphere sunk into the
floor of tests/core/test_sphere_lights.py (_floor_sphere_scene: centre
0.05 m up, r 0.35 m, 1,024 lights). Since session 12 such a point's pairs
are the disk's (sphere_lights.inside_disk), bounded by M_ub / (4 d^2)
(bounds.soft_inside_bound); before, every light faced away from it and
the point was black.

    .venv/bin/python tools/bench/bench_sphere_inside_bounds.py [--size 96x72] [--repeat 3]
    .venv/bin/python tools/bench/bench_sphere_inside_bounds.py --compare [--scene sunk|spot] [--size 96x72]

--compare: block cuts with the block group bound of the disk's pairs now
(blockcuts._soft_inside_groups -> bounds.soft_group_bound: the nodes'
sectors, the spot's cone, the disk-only rule) and before (session 13's,
kept here: M_ub over every direction / (4 d_box^2), max with the usual
bound), and plain cuts (a cut per pixel), on the sunk sphere or on the
spot sphere of _floor_spot_scene (0.3 m, 80 deg, its disk map out to
DISK_MAP_SPOT r); renders in this process, one thread, the variants
interleaved round by round (tools/bench/timers.py); per variant the wall
and CPU time (least of --repeat), mean cut and shadow rays per pixel, by
the floor point's distance to the centre, and the error against the
exact reference (no visibility grid in any variant: the bounds alone).

Prints, per floor point, the nodes of the sphere's lights only: how many
hold the point in their box (bound inf: refined), are bounded by 0, by
a finite positive value, and the root's bound over the sphere's value
there; then a render (error 2%, plain cuts and block cuts) against the
exact reference: the pixels whose floor point lies within 1.1 r of the
centre (the disk's pairs) and the others: their count, mean cut size,
largest relative error; and each render's wall time (the least of
--repeat renders, one process, threads as the renderer's default).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "core"))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from lightcuts_core.bounds import upper_bound_mg  # noqa: E402
from lightcuts_core.lightforest import LightForest  # noqa: E402
from lightcuts_core.shading import LUMINANCE, eval_mg  # noqa: E402
from lightcuts_core.visgrid import ForestLayout  # noqa: E402


def _soft_inside_groups_before(ub, rows, soft_rows, node_cone=None, terms=None) -> None:
    """blockcuts._soft_inside_groups as of 37cad32 (session 13), for
    --compare: max(ub, M_ub / (4 d^2)), d the distance of the block's box
    to the box of the node's centres, M_ub the block's material bound over
    every direction."""
    from lightcuts_core.blockcuts import _G_PMAX, _G_PMIN, BOUND_INFLATE, group_upper_bound_mg
    lo, hi, r = soft_rows[:, 0:3], soft_rows[:, 3:6], soft_rows[:, 6]
    gap = np.maximum(np.maximum(lo - rows[:, _G_PMAX], rows[:, _G_PMIN] - hi), 0)   # box to box
    d2 = np.einsum("ij,ij->i", gap, gap)
    sel = np.flatnonzero(d2 < r * r)
    if not sel.size:
        return
    f = sel.size
    mat = group_upper_bound_mg("directional", np.take(rows, sel, axis=0), np.full((f, 3), -1, np.float32),
                               np.full((f, 3), 1, np.float32))
    d2 = np.take(d2, sel)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(d2 > 0, np.float32(0.25) / d2, np.float32(np.inf)) * BOUND_INFLATE   # 1 / (4 d^2)
        b = mat * g[:, None]
    b[mat == 0] = 0
    ub[sel] = np.maximum(ub[sel], b)


def compare(args):
    """--compare: block cuts now / before and plain cuts, interleaved."""
    import test_sphere_lights as t
    from timers import best_interleaved
    from lightcuts_core import blockcuts, camera, sphere_lights
    from lightcuts_core.render import Renderer, RenderSettings
    if args.scene == "sunk":
        scene, rk = t._floor_sphere_scene(), round(float(sphere_lights.DISK_MAP), 4)
        bands = (0, 1.0, rk, 2.0, np.inf)
    else:
        scene, rk = t._floor_spot_scene(), round(float(sphere_lights.DISK_MAP_SPOT), 4)
        bands = (0, 1.0, 2.0, rk, np.inf)
    w, h = (int(v) for v in args.size.split("x"))
    scene = dataclasses.replace(scene, width=w, height=h).validate()
    c, r = scene.sphere_center[0].astype(np.float64), float(scene.sphere_radius[0])
    py, px = np.mgrid[0:scene.height, 0:scene.width]
    o, dr = camera.generate_rays(scene, px.ravel() + 0.5, py.ravel() + 0.5)
    tt = -o[:, 2] / np.minimum(dr[:, 2], -1e-9)
    dc = np.where(dr[:, 2] < 0, np.linalg.norm(o + tt[:, None] * dr - c, axis=1), np.inf).reshape(h, w) / r
    renderer = Renderer(scene)
    now = blockcuts._soft_inside_groups
    names = ("block cuts now", "block cuts before", "plain cuts")
    results = {}
    try:
        ref = renderer.render(RenderSettings(reference=True, processes=False, threads=1)).radiance @ LUMINANCE

        def run(name):
            blockcuts._soft_inside_groups = _soft_inside_groups_before if name == "block cuts before" else now
            kw = dict(block_cuts=name != "plain cuts", visibility_grid=False)
            try:
                t0 = time.process_time()
                res = renderer.render(RenderSettings(error=0.02, processes=False, threads=1, **kw))
                cpu = time.process_time() - t0
            finally:
                blockcuts._soft_inside_groups = now
            results.setdefault(name, []).append(cpu)
            results[name + " result"] = res

        fns = [lambda n=n: run(n) for n in names]
        run("block cuts now")                                   # (warm-up: caches, the forest's tables)
        results.clear()
        wall = best_interleaved(fns, max(args.repeat, 1), clock=time.perf_counter)
    finally:
        blockcuts._soft_inside_groups = now
        renderer.close()
    lit = ref > 1e-3 * ref.max()
    print(f"{args.scene} sphere (r {r:.2f} m, disk map {rk:.3g} r), {w}x{h}, error 2%, one thread; "
          f"wall / CPU the least of {max(args.repeat, 1)} interleaved rounds")
    for name in names:
        res = results[name + " result"]
        y = res.radiance @ LUMINANCE
        err = np.abs(y - ref) / np.maximum(ref, 1e-12)
        print(f"{name}: wall {wall[names.index(name)]:.3f} s, CPU {min(results[name]):.3f} s, "
              f"mean cut {res.cut_size.mean():.1f}, shadow rays/px {res.shadow_rays.mean():.1f}, "
              f"lit px mean |rel err| {100 * err[lit].mean():.3f}%, max {100 * err[lit].max():.3f}%")
        for a, b in zip(bands[:-1], bands[1:]):
            m = lit & (dc >= a) & (dc < b)
            if m.any():
                print(f"    {a:g}-{b:g} r: {int(m.sum())} px, mean cut {res.cut_size[m].mean():.1f}, "
                      f"shadow rays/px {res.shadow_rays[m].mean():.1f}, mean |rel err| {100 * err[m].mean():.3f}%, "
                      f"max {100 * err[m].max():.3f}%")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="96x72")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--compare", action="store_true")
    ap.add_argument("--scene", choices=("sunk", "spot"), default="sunk")
    args = ap.parse_args()
    if args.compare:
        return compare(args)
    import test_sphere_lights as t
    from lightcuts_core import camera
    from lightcuts_core.render import Renderer, RenderSettings
    from lightcuts_core import sphere_lights
    disk_map = getattr(sphere_lights, "DISK_MAP", 1.1)
    scene = t._floor_sphere_scene()
    w, h = (int(v) for v in args.size.split("x"))
    scene = dataclasses.replace(scene, width=w, height=h).validate()
    first, count = int(scene.sphere_first[0]), int(scene.sphere_count[0])
    c, r = scene.sphere_center[0].astype(np.float64), float(scene.sphere_radius[0])
    forest = LightForest.build(scene)
    layout = ForestLayout.of(forest)
    light = forest.rep[layout.leaf_node]
    oriented = np.flatnonzero(forest.kind == 1)
    # (a loop per node: a measurement, not a hot path)
    pure = np.array([k for k in oriented
                     if np.all((light[layout.start[k]:layout.start[k] + layout.count[k]] >= first)
                               & (light[layout.start[k]:layout.start[k] + layout.count[k]] < first + count))])
    soft_ball = getattr(forest, "soft_ball", None)
    depth = {}                                           # the sphere's nodes by depth below its root
    for k, level in enumerate(layout.levels):
        depth[k] = np.intersect1d(level, pure)
    top = min(k for k in depth if depth[k].size)
    for xy in [(0.8, 0.2), (0.95, 0.2), (0.8, 0.45), (1.05, 0.3)]:
        x = t._floor_points([xy])
        kw = {} if soft_ball is None else dict(soft_ball=soft_ball[pure])      # (none before session 12)
        ub = upper_bound_mg("oriented", x, np.zeros(pure.size, np.int64), forest.bbox_min[pure],
                            forest.bbox_max[pure], forest.cone_axis[pure], forest.cone_cos[pure], **kw)[:, 0]
        li = np.arange(first, first + count)
        mg, _, _ = eval_mg("oriented", x, np.zeros(count, np.int64), scene, li)
        value = float((mg[:, 0] * scene.oriented_intensity[li, 0]).sum())
        ratio = []
        for k in (top + 3, top + 6):                     # sum of the bounds of one level / the light
            nodes = depth.get(k, np.zeros(0, int))
            ratio.append(float((ub[np.searchsorted(pure, nodes)] * forest.intensity[nodes, 0]).sum()) / value
                         if value > 0 else float("nan"))
        d = float(np.linalg.norm(x.position[0] - c))
        print(f"floor point {xy} ({d:.3f} m from the centre, r {r:.2f}): {pure.size} nodes of the sphere's "
              f"lights; x in the box (inf) {int(np.isinf(ub).sum())}, bound 0 {int((ub == 0).sum())}, "
              f"finite > 0 {int((np.isfinite(ub) & (ub > 0)).sum())}; the sphere's light there {value:.4g}; "
              f"sum of the bounds of the 8 / 64 nodes 3 / 6 levels down, over it: {ratio[0]:.3g} / {ratio[1]:.3g}")
    py, px = np.mgrid[0:scene.height, 0:scene.width]
    o, dr = camera.generate_rays(scene, px.ravel() + 0.5, py.ravel() + 0.5)
    tt = -o[:, 2] / np.minimum(dr[:, 2], -1e-9)
    dc = np.where(dr[:, 2] < 0, np.linalg.norm(o + tt[:, None] * dr - c, axis=1), np.inf).reshape(scene.height,
                                                                                                 scene.width)
    renderer = Renderer(scene)
    try:
        ref = renderer.render(RenderSettings(reference=True)).radiance @ LUMINANCE
        for name, kw in (("plain", dict(block_cuts=False, visibility_grid=False)), ("block cuts", {})):
            wall = []
            for _ in range(max(args.repeat, 1)):
                t0 = time.perf_counter()
                res = renderer.render(RenderSettings(error=0.02, **kw))
                wall.append(time.perf_counter() - t0)
            print(f"{name}: render {min(wall):.3f} s (least of {len(wall)}), mean cut {res.cut_size.mean():.1f}")
            y = res.radiance @ LUMINANCE
            err = np.abs(y - ref) / np.maximum(ref, 1e-12)
            lit = ref > 1e-3 * ref.max()
            for label, m in (("within %.1f r" % float(disk_map), lit & (dc < float(disk_map) * r)),
                             ("farther", lit & (dc >= float(disk_map) * r))):
                print(f"{name}, {label}: {int(m.sum())} px, mean cut {res.cut_size[m].mean():.1f}, "
                      f"max |rel err| {100 * err[m].max():.3f}%")
    finally:
        renderer.close()


if __name__ == "__main__":
    main()
