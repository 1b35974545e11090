"""Shaft culling (lightcuts_core.shaft): the triangle BVH's build time and
the cost of a shaft test, on the conference room and the benchmark room.

    python -m tools.bench.shafts            (or: make bench-shafts)
    python -m tools.bench.shafts --renders room area partitions [--single] [--grid]
                                 [--ratios 4,8] [--repeat=2]
    python -m tools.bench.shafts --gate room area partitions

Shafts from 100,000 random shading points (area-weighted on the triangles,
offset along the normal towards the box) to random light-tree nodes' boxes.
With --renders: per scene (tools.bench.extensions' names) one renderer at
320x240 renders plain Lightcuts and lower bounds with the proofs kept
across renders, with a cold cache per render, and (--ratios) with other
PROOF_MIN_RATIO gates (compare_renders; with --single only), and prints the CPU seconds (this
process and the worker processes), cuts and shafts. --single: one
thread, no worker processes; --grid: the visibility grid on in every
variant. With --gate: the cost gate's counts at 160x120 (gate_counts).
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


def compare_renders(names, width=320, height=240, repeat=2, single=False, ratios=(), grid=False):
    """Plain and lower bounds (the bounds per (point, node), the default),
    one renderer per scene: "lower" keeps one FullVisibility across its
    renders (its proofs, and the worker processes' ones merged back with
    their tiles, shaftcells.CellShafts.merge), "lower, cold" gets a new one
    before every render (every shaft tested again, as when the workers'
    proofs were dropped at each render's end), "lower, ratio R" keeps its own
    with lightcuts.PROOF_MIN_RATIO = R (the cost gate: a proof is tried only
    above R x the threshold). Each variant renders once first (caches
    filling), then all `repeat` times interleaved; one line per render, then
    the medians of the interleaved renders (process CPU: this process and
    the workers). single: RenderSettings(threads=1, processes=False) (the
    ratio variants need it: worker processes keep their own
    PROOF_MIN_RATIO). grid: the visibility grid in every variant (built
    first, not timed)."""
    from lightcuts_core import lightcuts
    from lightcuts_core.fullvisibility import FullVisibility
    from lightcuts_core.render import Renderer, RenderSettings
    from tools.bench.extensions import _scene
    import tempfile
    if ratios and not single:
        raise ValueError("--ratios needs --single (worker processes keep their own PROOF_MIN_RATIO)")
    extra = dict(threads=1, processes=False) if single else {}
    default_ratio = lightcuts.PROOF_MIN_RATIO
    for name in names:
        renderer = Renderer(_scene(name, width, height))
        cache_dir = tempfile.mkdtemp(prefix="lightcuts-bench-cache-")
        if grid:
            renderer.visibility_grid(cache_dir)
        setup = renderer._setups[None]
        new_fv = lambda: FullVisibility(setup.scene, setup.forest, renderer.offset_scale)  # noqa: E731
        fvs = {"lower": new_fv(), "lower, cold": None}
        for r in ratios:
            fvs[f"lower, ratio {r:g}"] = new_fv()
        labels = ["plain", *fvs]
        cpu = {label: [] for label in labels}

        def once(label, tag):
            lower = label != "plain"
            if label == "lower, cold":
                fvs[label] = new_fv()
            setup.full_visibility = fvs.get(label)
            lightcuts.PROOF_MIN_RATIO = (float(label.rsplit(" ", 1)[1]) if "ratio" in label else default_ratio)
            t0, c0 = time.perf_counter(), time.process_time()
            res = renderer.render(RenderSettings(block_cuts=False, visibility_grid=grid, lower_bounds=lower,
                                                 visibility_cache_dir=cache_dir, **extra))
            st = res.stats
            c = time.process_time() - c0 + st.worker_cpu_seconds
            print(f"{name:11s} {label:20s} {tag:5s} wall {time.perf_counter() - t0:6.2f} s  cpu {c:6.2f} s  "
                  f"cut {st.cut_mean:6.1f}  shafts {st.shafts_tested} (empty {st.shafts_empty})", flush=True)
            return c

        for label in labels:
            once(label, "first")
        for _ in range(repeat):
            for label in labels:
                cpu[label].append(once(label, "again"))
        lightcuts.PROOF_MIN_RATIO = default_ratio
        base = float(np.median(cpu["plain"]))
        print(f"{name:11s} medians: " + ", ".join(
            f"{label} {np.median(cpu[label]):.2f} s ({100 * (np.median(cpu[label]) / base - 1):+.0f}%)"
            for label in labels), flush=True)
        renderer.close()


def gate_counts(names, ratios, width=160, height=120):
    """The cost gate's figures, counted (independent of the machine's load):
    per scene, plain and lower bounds at each PROOF_MIN_RATIO R (one
    thread), the cut, the (point, node) pairs given a lower bound
    (FullVisibility.bound_pairs: what the proofs' pipeline costs, per pair)
    and proven (.proofs), and per band of err / threshold between
    consecutive R the refinements saved per bounded pair and per proof
    (the band's saving: the difference of the cuts)."""
    from lightcuts_core import lightcuts
    from lightcuts_core.fullvisibility import FullVisibility
    from lightcuts_core.render import Renderer, RenderSettings
    from tools.bench.extensions import _scene
    default_ratio = lightcuts.PROOF_MIN_RATIO
    kw = dict(block_cuts=False, visibility_grid=False, threads=1, processes=False)
    n = width * height
    for name in names:
        renderer = Renderer(_scene(name, width, height))
        setup = renderer._setups[None]
        plain = renderer.render(RenderSettings(**kw)).stats.cut_mean
        rows = []
        for r in sorted(ratios):
            lightcuts.PROOF_MIN_RATIO = r
            fv = setup.full_visibility = FullVisibility(setup.scene, setup.forest, renderer.offset_scale)
            cut = renderer.render(RenderSettings(lower_bounds=True, **kw)).stats.cut_mean
            rows.append((r, (plain - cut) * n, fv.bound_pairs, fv.proofs))
            print(f"{name:11s} R {r:4g}: cut {cut:6.1f} (plain {plain:.1f}), refinements saved {(plain - cut) * n:9.0f}, "
                  f"bounded pairs {fv.bound_pairs:8d}, proofs {fv.proofs:7d}", flush=True)
        rows.append((float("inf"), 0.0, 0, 0))
        for (r0, s0, b0, p0), (r1, s1, b1, p1) in zip(rows, rows[1:]):
            print(f"{name:11s} band {r0:g} <= err/thr < {r1:g}: refinements saved per bounded pair "
                  f"{(s0 - s1) / max(b0 - b1, 1):.2f}, per proof {(s0 - s1) / max(p0 - p1, 1):.2f} "
                  f"({b0 - b1} pairs, {p0 - p1} proofs)", flush=True)
        lightcuts.PROOF_MIN_RATIO = default_ratio
        renderer.close()


def main():
    import sys
    if "--gate" in sys.argv:
        argv = sys.argv[sys.argv.index("--gate") + 1:]
        gate_counts([a for a in argv if not a.startswith("--")] or ["room", "area", "partitions"],
                    ratios=(2, 3, 4, 6))
        return
    if "--renders" in sys.argv:
        argv = sys.argv[sys.argv.index("--renders") + 1:]
        ratios = ()
        if "--ratios" in argv:
            i = argv.index("--ratios")
            ratios = tuple(float(x) for x in argv[i + 1].split(","))
            argv = argv[:i] + argv[i + 2:]
        args = [a for a in argv if not a.startswith("--")]
        compare_renders(args or ["room", "area", "partitions"], single="--single" in sys.argv, ratios=ratios,
                        repeat=int(next((a.split("=")[1] for a in argv if a.startswith("--repeat=")), 2)),
                        grid="--grid" in sys.argv)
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
