"""Shaft culling (lightcuts_core.shaft): the triangle BVH's build time and
the cost of a shaft test, on the conference room and the benchmark room.

    python -m tools.bench.shafts            (or: make bench-shafts)
    python -m tools.bench.shafts --renders room area partitions [--single]

Shafts from 100,000 random shading points (area-weighted on the triangles,
offset along the normal towards the box) to random light-tree nodes' boxes.
With --renders: per scene (tools.bench.extensions' names) one renderer at
320x240 renders plain Lightcuts and the proofs per surface cell
(shaftcells.py) with the lower bounds per (cell, node) (cached,
FullVisibility.cell_bounds, the default) and per (point, node) (the old
path), each once cold and then twice interleaved (warm caches), and prints
the CPU seconds (this process and the worker processes), cuts and shafts.
--single: one thread, no worker processes (the caches stay warm across
renders; worker processes start each render from the parent's copy).
"""

from __future__ import annotations

import time

import numpy as np

from lightcuts_core.lighttree import build_light_tree
from lightcuts_core.shadow import shadow_offset
from lightcuts_core.shaft import TriangleBVH, shafts_empty
from lightcuts_core.testscenes import room_with_point_lights
from tools.bench.objscene import conference_scene



def random_shafts(scene, n_shafts, rng):
    """Realistic shafts: apexes on random triangles (area weighted), offset
    along the face normal towards the box; boxes = random light-tree nodes."""
    tri = scene.tri_vertices.astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    t = rng.choice(tri.shape[0], n_shafts, p=area / area.sum())
    u, v = rng.random(n_shafts), rng.random(n_shafts)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    x = tri[t, 0] + u[:, None] * (tri[t, 1] - tri[t, 0]) + v[:, None] * (tri[t, 2] - tri[t, 0])
    n = np.cross(tri[t, 1] - tri[t, 0], tri[t, 2] - tri[t, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    kind = "omni" if scene.omni_position.shape[0] else "oriented"
    pos = getattr(scene, f"{kind}_position")
    tree = build_light_tree(kind, pos, getattr(scene, f"{kind}_intensity"),
                            scene.oriented_normal if kind == "oriented" else None,
                            scene_diagonal=scene.diagonal())
    node = rng.integers(0, tree.node_bbox_min.shape[0], n_shafts)
    bmin, bmax = tree.node_bbox_min[node], tree.node_bbox_max[node]
    towards = np.sum(n * (0.5 * (bmin + bmax) - x), axis=1) < 0
    n[towards] *= -1
    apex = (x + n * shadow_offset(scene)).astype(np.float32)
    return apex, bmin, bmax


def compare_renders(names, width=320, height=240, repeat=2, single=False):
    """Plain, lower bounds with the cells' bounds per (cell, node) (new,
    FullVisibility.cell_bounds) and with the bounds per (point, node) (old,
    cell_bounds=False), one renderer per scene: each lower-bound variant its
    own FullVisibility, rendered once cold (its caches empty), then every
    variant `repeat` times interleaved; one line per render, then the
    medians of the warm renders (process CPU: this process and the
    workers). single: RenderSettings(threads=1, processes=False), so that
    the caches stay warm across renders (worker processes get the parent's
    copy with each render's set-up and drop theirs at its end)."""
    from lightcuts_core.fullvisibility import FullVisibility
    from lightcuts_core.render import Renderer, RenderSettings
    from tools.bench.extensions import _scene
    extra = dict(threads=1, processes=False) if single else {}
    for name in names:
        renderer = Renderer(_scene(name, width, height))
        setup = renderer._setups[None]
        fvs = {}
        for label, cell_bounds in (("lower, cell bounds", True), ("lower, point bounds", False)):
            fv = FullVisibility(setup.scene, setup.forest, renderer.offset_scale)
            fv.cell_bounds = cell_bounds
            fvs[label] = fv
        labels = ["plain", *fvs]
        cpu = {label: [] for label in labels}

        def once(label, tag):
            lower = label != "plain"
            setup.full_visibility = fvs.get(label)
            t0, c0 = time.perf_counter(), time.process_time()
            res = renderer.render(RenderSettings(block_cuts=False, visibility_grid=False, lower_bounds=lower,
                                                 **extra))
            st = res.stats
            c = time.process_time() - c0 + st.worker_cpu_seconds
            print(f"{name:11s} {label:20s} {tag:4s} wall {time.perf_counter() - t0:6.2f} s  cpu {c:6.2f} s  "
                  f"cut {st.cut_mean:6.1f}  shafts {st.shafts_tested} (empty {st.shafts_empty})", flush=True)
            return c

        for label in labels:
            once(label, "cold")
        for _ in range(repeat):
            for label in labels:
                cpu[label].append(once(label, "warm"))
        base = float(np.median(cpu["plain"]))
        print(f"{name:11s} warm medians: " + ", ".join(
            f"{label} {np.median(cpu[label]):.2f} s ({100 * (np.median(cpu[label]) / base - 1):+.0f}%)"
            for label in labels), flush=True)
        renderer.close()


def main():
    import sys
    if "--renders" in sys.argv:
        args = [a for a in sys.argv[sys.argv.index("--renders") + 1:] if not a.startswith("--")]
        compare_renders(args or ["room", "area", "partitions"], single="--single" in sys.argv)
        return
    rng = np.random.default_rng(0)
    for name, make in (("conference", lambda: conference_scene(n_lights=4000)),
                       ("room_with_point_lights", lambda: room_with_point_lights())):
        scene = make()
        t0 = time.perf_counter()
        bvh = TriangleBVH(scene.tri_vertices)
        t_build = time.perf_counter() - t0
        n_shafts = 100_000
        apex, bmin, bmax = random_shafts(scene, n_shafts, rng)
        stats = {}
        t0, c0 = time.perf_counter(), time.process_time()
        empty = shafts_empty(bvh, apex, bmin, bmax, stats=stats)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        print(f"{name:24s} T={scene.tri_vertices.shape[0]:6d} build {t_build * 1e3:7.1f} ms  "
              f"{n_shafts} shafts {dt:6.2f} s = {dt / n_shafts * 1e9:7.0f} ns/shaft "
              f"(cpu {dc / n_shafts * 1e9:7.0f})  "
              f"empty {empty.mean():.3f}  node pairs/shaft {stats['pairs_node'] / n_shafts:.1f}  "
              f"tri pairs/shaft {stats['pairs_triangle'] / n_shafts:.1f}")


if __name__ == "__main__":
    main()
