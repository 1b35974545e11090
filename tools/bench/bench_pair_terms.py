"""Per-pair cost of the normal map's terms in ``shading.eval_mg`` (issue 13):
the (point, light) pairs of real block cuts, recorded from one render of
``bench_textures``' room (normal map only, and plain nodes for comparison),
then replayed alone in this process, in ns per pair:

- ``_eval_mg_block`` whole (every pair of the recorded calls);
- ``bump_shadowing`` (the bump / normal-map shadowing term) on the same
  pairs: its bump rows gathered as ``_eval_mg_block`` gathers them, and
  the term's own arithmetic;
- the GGX lobe (``_ggx_lobe``) on its pairs, per GGX pair.

    .venv/bin/python tools/bench/bench_pair_terms.py [--repeat 7] [--calls 120] [--size 160x120]

The recorded calls are the first --calls of the render (one thread; which
calls come first varies a little between runs, so compare ns per pair, not
the pair counts). Times are thread CPU, the best of --repeat passes over
the calls (the machine is shared: the best pass is the one least disturbed).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_textures  # noqa: E402  (the benchmark's scene and materials)
from timers import best_of  # noqa: E402

from lightcuts_core import shading, testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402


def record(variant, width, height, n_calls):
    """[(points, point_idx, fl, light_idx)] of the first n_calls
    _eval_mg_block calls of one render of the variant ("c" plain nodes,
    "n" normal map only)."""
    textures, normal_map = {"c": (False, False), "n": (False, True)}[variant]
    scene = bench_textures.textured(testscenes.room_with_point_lights(1000, width, height), textures, normal_map)
    calls = []
    original = shading._eval_mg_block

    def recording(points, point_idx, fl, light_idx, mg, wi, dist):
        if len(calls) < n_calls and not isinstance(point_idx, slice) and light_idx.size >= 1024:
            calls.append((points, np.array(point_idx), fl, np.array(light_idx)))
        return original(points, point_idx, fl, light_idx, mg, wi, dist)

    renderer = Renderer(scene)
    shading._eval_mg_block = recording
    try:
        renderer.render(RenderSettings(visibility_grid=False, processes=False, threads=1))
    finally:
        shading._eval_mg_block = original
        renderer.close()
    return calls


def directions(points, point_idx, fl, light_idx):
    """(wx, wy, wz) contiguous unit directions of the pairs, as _eval_mg_block forms them."""
    r = light_idx.size
    mg = np.empty((r, 3), np.float32, order="F")
    wi = np.empty((r, 3), np.float32)
    dist = np.empty(r, np.float32)
    shading._eval_mg_block(points, point_idx, fl, light_idx, mg, wi, dist)
    return tuple(np.ascontiguousarray(wi[:, k]) for k in range(3))


def measure(calls, repeat):
    """ns per pair: (eval_mg_block, bump gather + term, bump term alone, GGX lobe per GGX pair, pairs, GGX pairs)."""
    pairs = sum(c[3].size for c in calls)
    buffers = [(np.empty((c[3].size, 3), np.float32, order="F"), np.empty((c[3].size, 3), np.float32),
                np.empty(c[3].size, np.float32)) for c in calls]

    def whole():
        for (points, pidx, fl, lidx), (mg, wi, dist) in zip(calls, buffers):
            shading._eval_mg_block(points, pidx, fl, lidx, mg, wi, dist)
    t_whole = best_of(whole, repeat)

    bump = []
    for points, pidx, fl, lidx in calls:
        table = shading._bump_diffuse_table(points)
        if table is not None:
            bump.append((table, pidx, directions(points, pidx, fl, lidx)))
    t_bump = t_term = np.nan
    if bump:
        bump_pairs = sum(b[1].size for b in bump)

        def gather_and_term():
            for table, pidx, (wx, wy, wz) in bump:
                rows = np.take(table, pidx, axis=0)
                shading.bump_shadowing(rows[:, 4:8], wx, wy, wz)
        gathered = [(np.take(table, pidx, axis=0), w) for table, pidx, w in bump]

        def term():
            for rows, (wx, wy, wz) in gathered:
                shading.bump_shadowing(rows[:, 4:8], wx, wy, wz)
        t_bump = best_of(gather_and_term, repeat) / bump_pairs * 1e9
        t_term = best_of(term, repeat) / bump_pairs * 1e9

    ggx = []
    for points, pidx, fl, lidx in calls:
        if points.ggx_lobe is None:
            continue
        geo = np.take(shading._point_tables(points)[0], pidx, axis=0)
        if not (geo[:, 7] != 0).any():
            continue
        wx, wy, wz = directions(points, pidx, fl, lidx)
        cos_i = np.maximum(geo[:, 3] * wx + geo[:, 4] * wy + geo[:, 5] * wz, 0)
        valid = None
        table = shading._bump_diffuse_table(points)
        if table is not None:
            _, valid = shading.bump_shadowing(np.take(table, pidx, axis=0)[:, 4:8], wx, wy, wz)
        ggx.append((np.zeros((pidx.size, 3), np.float32), geo, points, pidx, cos_i, wx, wy, wz, valid))
    ggx_pairs = sum(int((g[1][:, 7] != 0).sum()) for g in ggx)
    t_ggx = np.nan
    if ggx_pairs:
        def lobe():
            for mg, geo, points, pidx, cos_i, wx, wy, wz, valid in ggx:
                shading._ggx_lobe(mg, geo, points, None, pidx, cos_i, wx, wy, wz, None, valid)
        t_ggx = best_of(lobe, repeat) / ggx_pairs * 1e9
    return t_whole / pairs * 1e9, t_bump, t_term, t_ggx, pairs, ggx_pairs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--calls", type=int, default=120)
    ap.add_argument("--size", default="160x120")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    for variant, name in (("c", "plain nodes"), ("n", "normal map only")):
        calls = record(variant, width, height, args.calls)
        whole, bump, term, ggx, pairs, ggx_pairs = measure(calls, args.repeat)
        print(f"{name}: {len(calls)} calls, {pairs:,} pairs ({ggx_pairs:,} GGX), thread CPU best of {args.repeat}: "
              f"_eval_mg_block {whole:.1f} ns/pair; bump term {bump:.1f} ns/pair with its gather, "
              f"{term:.1f} ns/pair alone; GGX lobe {ggx:.1f} ns per GGX pair")


if __name__ == "__main__":
    main()
