"""Per-pair cost of the single-point bounds (``bounds.error_bound``, issue
13): the (point, node) pairs of real block cuts' single-point bounds (a
block of one point, and a cut's refinement), recorded from one render of
``bench_textures``' room (plain nodes, normal map only), then replayed
alone in this process, in ns per pair:

- ``error_bound`` whole, per pair of the recorded calls;
- its GGX part, per GGX pair: ``bounds._glossy_lobe`` on the calls' GGX
  pairs (their mirror and back frames' box trick, D bound, Fresnel bound).

    .venv/bin/python tools/bench/bench_point_bounds.py [--repeat 15] [--calls 200] [--size 160x120]

The recorded calls are the first --calls with at least 256 pairs (one
thread). Times are thread CPU, the best of --repeat passes over the calls,
"now" (this tree's ``_glossy_lobe``) and "before" (the formulation before
the column-wise Fresnel bound, kept as the reference in
tests/core/test_ggx_bound_fast.py) alternating pass by pass in this process
(the machine's load drifts; compare the two columns of one run).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_textures  # noqa: E402  (the benchmark's scene and materials)
from timers import best_interleaved  # noqa: E402

from lightcuts_core import bounds, testscenes  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "core"))
from test_ggx_bound_fast import old_glossy_lobe  # noqa: E402  (the formulation before)
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402


def record(variant, width, height, n_calls):
    """[(args, kwargs)] of the first n_calls bounds.error_bound calls (>= 256
    pairs) of one render of the variant ("c" plain nodes, "n" normal map only)."""
    textures, normal_map = {"c": (False, False), "n": (False, True)}[variant]
    scene = bench_textures.textured(testscenes.room_with_point_lights(1000, width, height), textures, normal_map)
    calls = []
    original = bounds.error_bound

    def recording(kind, points, point_idx, table, node_idx, *rest, **kw):
        if len(calls) < n_calls and np.size(node_idx) >= 256:
            calls.append((kind, points, np.array(point_idx), table, np.array(node_idx)) + tuple(rest))
        return original(kind, points, point_idx, table, node_idx, *rest, **kw)

    renderer = Renderer(scene)
    bounds.error_bound = recording
    try:
        renderer.render(RenderSettings(visibility_grid=False, processes=False, threads=1))
    finally:
        bounds.error_bound = original
        renderer.close()
    return calls


def glossy_inputs(call):
    """The arguments of _glossy_lobe for the GGX pairs of one recorded call, or None."""
    kind, points, pt, table, nodes = call[:5]
    widen = call[7] if len(call) > 7 else 0.0
    if points.ggx_lobe is None:
        return None
    g = np.flatnonzero(np.take(points.ggx_lobe, pt))
    if not g.size:
        return None
    node = np.take(table.base, np.take(nodes, g), axis=0)
    x = None if kind == "directional" else np.take(points.position, np.take(pt, g), axis=0)
    _, _, c2, s, m2 = bounds._box(node[:, 0:3], node[:, 3:6], x)
    return points, np.take(pt, g), np.arange(g.size), c2, s, m2, widen


def measure(calls, repeat):
    """ns per pair of error_bound and ns per GGX pair of _glossy_lobe, each
    (now, before); pairs, GGX pairs."""
    pairs = sum(c[4].size for c in calls)
    now_lobe = bounds._glossy_lobe

    def whole(lobe_fn):
        def run():
            bounds._glossy_lobe = lobe_fn
            try:
                for c in calls:
                    bounds.error_bound(*c)
            finally:
                bounds._glossy_lobe = now_lobe
        return run
    t_whole = best_interleaved([whole(now_lobe), whole(old_glossy_lobe)], repeat)
    ggx = [g for g in map(glossy_inputs, calls) if g is not None]
    ggx_pairs = sum(g[1].size for g in ggx)

    def lobe(fn):
        def run():
            for g in ggx:
                fn(*g)
        return run
    t_ggx = best_interleaved([lobe(now_lobe), lobe(old_glossy_lobe)], repeat) if ggx_pairs else [np.nan] * 2
    return ([t / pairs * 1e9 for t in t_whole], [t / max(ggx_pairs, 1) * 1e9 for t in t_ggx], pairs, ggx_pairs)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--size", default="160x120")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    for variant, name in (("c", "plain nodes"), ("n", "normal map only")):
        calls = record(variant, width, height, args.calls)
        whole, ggx, pairs, ggx_pairs = measure(calls, args.repeat)
        print(f"{name}: {len(calls)} calls, {pairs:,} pairs ({ggx_pairs:,} GGX), thread CPU best of {args.repeat}: "
              f"error_bound {whole[0]:.1f} ns/pair (before {whole[1]:.1f}); "
              f"GGX pairs' _glossy_lobe {ggx[0]:.1f} ns per GGX pair (before {ggx[1]:.1f})")


if __name__ == "__main__":
    main()
